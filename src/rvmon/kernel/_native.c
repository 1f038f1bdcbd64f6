/* The monitor's hot loops, compiled (rvmon.kernel says where each is used).
 *
 * Every function restates a Python definition, which stays the reference and
 * the fallback when this module is not built; the tests compare each pair.
 *
 * - Arithmetic (pairs, comparison, conflicts, assignment, largest, pair_records,
 *   shift, align, place_boxes, rows_of): the same IEEE double operations
 *   in the same order.
 *   The module is compiled with -ffp-contract=off so that no fused
 *   multiply-add changes a bit; sin, cos and sqrt are the C library's, as
 *   Python's are.
 * - zones(): a straight path needs only subtractions and comparisons, so
 *   its zones are exact. On a curve, atan2 and hypot may differ from
 *   Python's in the last bits, so a point whose path coordinates lie within
 *   a relative 1e-12 of any decision is returned as -1, "undecided", and the
 *   caller places it with zone_of (the definition). So are all points of
 *   the rare ROIs that zone_of treats specially (paths longer than one turn,
 *   turns tighter than the half-width).
 * - rows_of() returns None for a value that is not a float: Python's int
 *   arithmetic is then the definition. codes_of() returns None for a class
 *   name the class table has not met (it interns it), comparison() None for
 *   blocks beyond its candidate limit and the pairs alone for anything but a
 *   green lean comparison (decide() finishes those).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#include <math.h>

#include <stdint.h>
#include <string.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#define CONFIRM 1e-12
/* The largest object index accepted (lists are bounded far below it by the spec's limit). */
#define MAX_INDEX 100000000

static PyObject *name_id;
static PyObject *name_box, *name_depth, *name_class, *name_confidence, *name_left, *name_top, *name_width, *name_height;

/* Fields of msgspec structs, read through their member descriptors: an object of exactly the
 * descriptor's type has the field at the member's offset (what CPython's own attribute cache does);
 * any other object goes through getattr. */
typedef struct {
    PyObject *name;
    PyTypeObject *owner;
    Py_ssize_t offset;
} Field;

static int
field_of(PyObject *type, PyObject *name, Field *out)
{
    out->name = name;
    out->owner = NULL;
    out->offset = -1;
    if (!PyType_Check(type)) {
        return 0;
    }
    PyObject *descr = PyDict_GetItemWithError(((PyTypeObject *)type)->tp_dict, name);
    if (descr == NULL) {
        return PyErr_Occurred() ? -1 : 0;
    }
    if (Py_IS_TYPE(descr, &PyMemberDescr_Type)) {
        PyMemberDef *member = ((PyMemberDescrObject *)descr)->d_member;
        if (member->type == T_OBJECT_EX && !(member->flags & READ_RESTRICTED)) {
            out->owner = PyDescr_TYPE(descr);
            out->offset = member->offset;
        }
    }
    return 0;
}

/* The field's value (a new reference), or NULL with an exception set. */
static PyObject *
field_value(PyObject *object, const Field *field)
{
    if (field->owner != NULL && Py_TYPE(object) == field->owner) {
        PyObject *value = *(PyObject **)((char *)object + field->offset);
        if (value != NULL) {
            Py_INCREF(value);
            return value;
        }
    }
    return PyObject_GetAttr(object, field->name);
}

static PyObject *name_x, *name_y, *name_distance, *name_vx, *name_vy;
static PyObject *empty_tuple;

/* rows_of(objects, DetectedObject) -> [(distance, x, y, width, height, confidence), ...], or None
 *
 * ObjectList.from_event's rows: the objects' own number objects, distance
 * sqrt(x*x + y*y) when none is given. None when a value is not a float (the
 * caller's Python definition then decides, with Python's int arithmetic).
 */
static PyObject *
rows_of(PyObject *self, PyObject *args)
{
    PyObject *objects, *type;
    if (!PyArg_ParseTuple(args, "O!O", &PyList_Type, &objects, &type)) {
        return NULL;
    }
    PyObject *names[6] = {name_distance, name_x, name_y, name_width, name_height, name_confidence};
    Field fields[6];
    for (int m = 0; m < 6; m++) {
        if (field_of(type, names[m], &fields[m]) < 0) {
            return NULL;
        }
    }
    Py_ssize_t n = PyList_GET_SIZE(objects);
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *object = PyList_GET_ITEM(objects, k), *row = PyTuple_New(6);
        if (row == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, k, row);
        for (int m = 0; m < 6; m++) {
            PyObject *value = field_value(object, &fields[m]);
            if (value == NULL) {
                goto fail;
            }
            PyTuple_SET_ITEM(row, m, value);
            if (m > 0 && !PyFloat_CheckExact(value)) {
                Py_DECREF(out);
                Py_RETURN_NONE;
            }
        }
        PyObject *given = PyTuple_GET_ITEM(row, 0);
        if (given == Py_None) {
            double x = PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(row, 1)), y = PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(row, 2));
            PyObject *distance = PyFloat_FromDouble(sqrt(x * x + y * y));
            if (distance == NULL) {
                goto fail;
            }
            PyTuple_SET_ITEM(row, 0, distance);
            Py_DECREF(given);
        }
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

/* motion_of(objects, DetectedObject) -> [(vx, vy, given_distance), ...], or None when every object is static
 *
 * ObjectList.motion: per object its velocity components (None where not given) and whether it gives its
 * distance; None when no object has a velocity or a distance of its own.
 */
static PyObject *
motion_of(PyObject *self, PyObject *args)
{
    PyObject *objects, *type;
    if (!PyArg_ParseTuple(args, "O!O", &PyList_Type, &objects, &type)) {
        return NULL;
    }
    Field fields[3];
    if (field_of(type, name_vx, &fields[0]) < 0 || field_of(type, name_vy, &fields[1]) < 0
        || field_of(type, name_distance, &fields[2]) < 0) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(objects);
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    int moving = 0;
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *object = PyList_GET_ITEM(objects, k), *entry = PyTuple_New(3);
        if (entry == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, k, entry);
        for (int m = 0; m < 3; m++) {
            PyObject *value = field_value(object, &fields[m]);
            if (value == NULL) {
                goto fail;
            }
            if (m == 2) {
                PyObject *given = value == Py_None ? Py_False : Py_True;
                Py_DECREF(value);
                Py_INCREF(given);
                value = given;
                moving |= given == Py_True;
            }
            else {
                moving |= value != Py_None;
            }
            PyTuple_SET_ITEM(entry, m, value);
        }
    }
    if (!moving) {
        Py_DECREF(out);
        Py_RETURN_NONE;
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

/* codes_of(objects, type, seen) -> the class codes of objects, or None
 *
 * ClassTable.codes for names it has seen: seen maps a class name as written
 * to (canonical name, code). None when a name is not in seen yet (the class
 * table interns it).
 */
static PyObject *
codes_of(PyObject *self, PyObject *args)
{
    PyObject *objects, *type, *seen;
    if (!PyArg_ParseTuple(args, "O!OO!", &PyList_Type, &objects, &type, &PyDict_Type, &seen)) {
        return NULL;
    }
    Field field;
    if (field_of(type, name_class, &field) < 0) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(objects);
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *name = field_value(PyList_GET_ITEM(objects, k), &field);
        if (name == NULL) {
            goto fail;
        }
        PyObject *hit = PyDict_GetItemWithError(seen, name);
        Py_DECREF(name);
        if (hit == NULL) {
            if (PyErr_Occurred()) {
                goto fail;
            }
            Py_DECREF(out);
            Py_RETURN_NONE;
        }
        if (!PyTuple_Check(hit) || PyTuple_GET_SIZE(hit) != 2) {
            PyErr_SetString(PyExc_TypeError, "seen maps a name to (canonical name, code)");
            goto fail;
        }
        PyList_SET_ITEM(out, k, Py_NewRef(PyTuple_GET_ITEM(hit, 1)));
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

/* kept_index(rows, floor) -> [k for k, row in enumerate(rows) if row[5] >= floor] (Python's comparison). */
static PyObject *
kept_index(PyObject *self, PyObject *args)
{
    PyObject *rows, *floor;
    if (!PyArg_ParseTuple(args, "O!O", &PyList_Type, &rows, &floor)) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(rows);
    PyObject *out = PyList_New(0);
    int fast = PyFloat_CheckExact(floor);
    double limit = fast ? PyFloat_AS_DOUBLE(floor) : 0.0;
    for (Py_ssize_t k = 0; out != NULL && k < n; k++) {
        PyObject *row = PyList_GET_ITEM(rows, k);
        if (!(PyTuple_Check(row) || PyList_Check(row)) || PySequence_Fast_GET_SIZE(row) < 6) {
            PyErr_SetString(PyExc_TypeError, "a row is a tuple or list of six numbers");
            Py_CLEAR(out);
            break;
        }
        PyObject *confidence = PySequence_Fast_GET_ITEM(row, 5);
        int keep = fast && PyFloat_CheckExact(confidence) ? PyFloat_AS_DOUBLE(confidence) >= limit
                                                          : PyObject_RichCompareBool(confidence, floor, Py_GE);
        PyObject *index = keep > 0 ? PyLong_FromSsize_t(k) : NULL;
        if (keep < 0 || (keep > 0 && (index == NULL || PyList_Append(out, index) < 0))) {
            Py_XDECREF(index);
            Py_CLEAR(out);
            break;
        }
        Py_XDECREF(index);
    }
    return out;
}

#define BOUNDARY_TOLERANCE 1e-9

/* Row fields: distance, x, y, width, height, confidence. */
static int
row_values(PyObject *row, double *out, Py_ssize_t count)
{
    if (!(PyTuple_Check(row) || PyList_Check(row)) || PySequence_Fast_GET_SIZE(row) < count) {
        PyErr_Format(PyExc_TypeError, "expected a tuple or list of at least %zd numbers", count);
        return -1;
    }
    for (Py_ssize_t k = 0; k < count; k++) {
        PyObject *item = PySequence_Fast_GET_ITEM(row, k);
        double value = PyFloat_CheckExact(item) ? PyFloat_AS_DOUBLE(item) : PyFloat_AsDouble(item);
        if (value == -1.0 && PyErr_Occurred()) {
            return -1;
        }
        out[k] = value;
    }
    return 0;
}

static int
index_values(PyObject *list, Py_ssize_t *out, Py_ssize_t bound)
{
    Py_ssize_t n = PyList_GET_SIZE(list);
    for (Py_ssize_t k = 0; k < n; k++) {
        Py_ssize_t value = PyLong_AsSsize_t(PyList_GET_ITEM(list, k));
        if (value == -1 && PyErr_Occurred()) {
            return -1;
        }
        if (value < 0 || value >= bound) {
            PyErr_SetString(PyExc_IndexError, "object index out of range");
            return -1;
        }
        out[k] = value;
    }
    return 0;
}

/* A list of the rows' fields [distance, x, y, width, height] as a C array (n x 5). */
static double *
rows_matrix(PyObject *rows, Py_ssize_t *n)
{
    *n = PyList_GET_SIZE(rows);
    double *matrix = PyMem_Malloc(sizeof(double) * 5 * (*n > 0 ? *n : 1));
    if (matrix == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t k = 0; k < *n; k++) {
        if (row_values(PyList_GET_ITEM(rows, k), matrix + 5 * k, 5) < 0) {
            PyMem_Free(matrix);
            return NULL;
        }
    }
    return matrix;
}

static long *
codes_array(PyObject *codes, Py_ssize_t n)
{
    if (PyList_GET_SIZE(codes) != n) {
        PyErr_SetString(PyExc_ValueError, "one class code per row");
        return NULL;
    }
    long *out = PyMem_Malloc(sizeof(long) * (n > 0 ? n : 1));
    if (out == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        out[k] = PyLong_AsLong(PyList_GET_ITEM(codes, k));
        if (out[k] == -1 && PyErr_Occurred()) {
            PyMem_Free(out);
            return NULL;
        }
    }
    return out;
}

typedef struct {
    Py_ssize_t row, col;
    double diff[4];
} Pair;

typedef struct {
    Pair *items;
    Py_ssize_t size, capacity;
} PairBuffer;

static int
push(PairBuffer *buffer, Pair pair)
{
    if (buffer->size == buffer->capacity) {
        Py_ssize_t capacity = buffer->capacity ? 2 * buffer->capacity : 64;
        Pair *items = PyMem_Realloc(buffer->items, sizeof(Pair) * capacity);
        if (items == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        buffer->capacity = capacity;
        buffer->items = items;
    }
    buffer->items[buffer->size++] = pair;
    return 0;
}

static PyObject *index_list(const Py_ssize_t *values, Py_ssize_t n); /* the indices as a list of ints */

/* The compatible pairs of one block, im[0..n_mine) x it[0..n_theirs) (object indices), in that order. */
static int
block_of(const double *a, const long *ca, const double *b, const long *cb, const Py_ssize_t *im, Py_ssize_t n_mine,
         const Py_ssize_t *it, Py_ssize_t n_theirs, const double *limit, int same_class, PairBuffer *out)
{
    for (Py_ssize_t x = 0; x < n_mine; x++) {
        Py_ssize_t i = im[x];
        const double *p = a + 5 * i;
        for (Py_ssize_t y = 0; y < n_theirs; y++) {
            Py_ssize_t j = it[y];
            if (same_class && ca[i] != cb[j]) {
                continue;
            }
            const double *q = b + 5 * j;
            double dx = p[1] - q[1], dy = p[2] - q[2];
            double position = sqrt(dx * dx + dy * dy);
            if (!(position <= limit[1])) {
                continue;
            }
            double distance = fabs(p[0] - q[0]), width = fabs(p[3] - q[3]), height = fabs(p[4] - q[4]);
            if (distance <= limit[0] && width <= limit[2] && height <= limit[3]) {
                Pair pair = {i, j, {distance, position, width, height}};
                if (push(out, pair) < 0) {
                    return -1;
                }
            }
        }
    }
    return 0;
}

/* block_of for a block given as two lists of object indices. */
static int
block(const double *a, const long *ca, Py_ssize_t na, const double *b, const long *cb, Py_ssize_t nb, PyObject *mine,
      PyObject *theirs, const double *limit, int same_class, PairBuffer *out)
{
    if (!PyList_Check(mine) || !PyList_Check(theirs)) {
        PyErr_SetString(PyExc_TypeError, "a block is two lists of object indices");
        return -1;
    }
    Py_ssize_t n_mine = PyList_GET_SIZE(mine), n_theirs = PyList_GET_SIZE(theirs);
    Py_ssize_t *im = PyMem_Malloc(sizeof(Py_ssize_t) * (n_mine + n_theirs + 1));
    if (im == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    Py_ssize_t *it = im + n_mine;
    int status = -1;
    if (index_values(mine, im, na) == 0 && index_values(theirs, it, nb) == 0) {
        status = block_of(a, ca, b, cb, im, n_mine, it, n_theirs, limit, same_class, out);
    }
    PyMem_Free(im);
    return status;
}

static int
pair_order(const void *left, const void *right)
{
    const Pair *p = left, *q = right;
    if (p->row != q->row) {
        return p->row < q->row ? -1 : 1;
    }
    return p->col < q->col ? -1 : (p->col > q->col);
}

/* Sorts the pairs into increasing (row, col) order; 1 when no row and no column occurs twice (the
 * matching is forced), 0 when one does, -1 on error. */
static int
sort_pairs(PairBuffer *found, Py_ssize_t na, Py_ssize_t nb)
{
    int ordered = 1; /* one block of ascending rows and columns is in order already */
    for (Py_ssize_t k = 1; k < found->size && ordered; k++) {
        ordered = pair_order(found->items + k - 1, found->items + k) < 0;
    }
    if (!ordered) { /* qsort needs a real array, even for zero elements: here size > 1 */
        qsort(found->items, found->size, sizeof(Pair), pair_order);
    }
    unsigned char *used = PyMem_Calloc(na + nb + 1, 1);
    if (used == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    int disjoint = 1;
    for (Py_ssize_t k = 0; k < found->size && disjoint; k++) {
        unsigned char *row = used + found->items[k].row, *col = used + na + found->items[k].col;
        disjoint = !*row && !*col;
        *row = *col = 1;
    }
    PyMem_Free(used);
    return disjoint;
}

/* A tuple of four floats (a new reference). */
static PyObject *
float_tuple4(const double *value)
{
    PyObject *out = PyTuple_New(4);
    if (out == NULL) {
        return NULL;
    }
    for (int m = 0; m < 4; m++) {
        PyObject *item = PyFloat_FromDouble(value[m]);
        if (item == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, m, item);
    }
    return out;
}

/* The pairs as the lists rows, cols and diffs (new references, all NULL on error). */
static int
pair_lists(const PairBuffer *found, PyObject **rows, PyObject **cols, PyObject **diffs)
{
    *rows = PyList_New(found->size);
    *cols = PyList_New(found->size);
    *diffs = PyList_New(found->size);
    if (*rows == NULL || *cols == NULL || *diffs == NULL) {
        goto fail;
    }
    for (Py_ssize_t k = 0; k < found->size; k++) {
        const Pair *pair = found->items + k;
        PyObject *row = PyLong_FromSsize_t(pair->row), *col = PyLong_FromSsize_t(pair->col), *diff = float_tuple4(pair->diff);
        if (row == NULL || col == NULL || diff == NULL) {
            Py_XDECREF(row);
            Py_XDECREF(col);
            Py_XDECREF(diff);
            goto fail;
        }
        PyList_SET_ITEM(*rows, k, row);
        PyList_SET_ITEM(*cols, k, col);
        PyList_SET_ITEM(*diffs, k, diff);
    }
    return 0;
fail:
    Py_CLEAR(*rows);
    Py_CLEAR(*cols);
    Py_CLEAR(*diffs);
    return -1;
}

/* pairs(rows_a, codes_a, rows_b, codes_b, blocks, limits, same_class) -> (rows, cols, diffs, disjoint)
 *
 * Every (i, j) of each block (mine, theirs) whose differences satisfy the
 * limits (already widened by the tolerance) and, with same_class, whose class
 * codes agree, in increasing (row, col) order; diffs holds (distance,
 * position, width, height) tuples. disjoint: no row and no column occurs
 * twice (the matching is forced).
 */
static PyObject *
pairs(PyObject *self, PyObject *args)
{
    PyObject *rows_a, *codes_a, *rows_b, *codes_b, *blocks;
    double limit[4];
    int same_class;
    if (!PyArg_ParseTuple(args, "O!O!O!O!O!(dddd)p", &PyList_Type, &rows_a, &PyList_Type, &codes_a, &PyList_Type, &rows_b,
                          &PyList_Type, &codes_b, &PyTuple_Type, &blocks, &limit[0], &limit[1], &limit[2], &limit[3],
                          &same_class)) {
        return NULL;
    }
    Py_ssize_t na, nb;
    double *a = NULL, *b = NULL;
    long *ca = NULL, *cb = NULL;
    PairBuffer found = {NULL, 0, 0};
    PyObject *out_rows = NULL, *out_cols = NULL, *out_diffs = NULL, *result = NULL;

    if ((a = rows_matrix(rows_a, &na)) == NULL || (b = rows_matrix(rows_b, &nb)) == NULL) {
        goto done;
    }
    if (same_class && ((ca = codes_array(codes_a, na)) == NULL || (cb = codes_array(codes_b, nb)) == NULL)) {
        goto done;
    }
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(blocks); k++) {
        PyObject *pair = PyTuple_GET_ITEM(blocks, k);
        if (!PyTuple_Check(pair) || PyTuple_GET_SIZE(pair) != 2) {
            PyErr_SetString(PyExc_TypeError, "a block is a (mine, theirs) tuple");
            goto done;
        }
        if (block(a, ca, na, b, cb, nb, PyTuple_GET_ITEM(pair, 0), PyTuple_GET_ITEM(pair, 1), limit, same_class, &found) < 0) {
            goto done;
        }
    }
    int disjoint = sort_pairs(&found, na, nb);
    if (disjoint < 0 || pair_lists(&found, &out_rows, &out_cols, &out_diffs) < 0) {
        goto done;
    }
    result = Py_BuildValue("(OOOO)", out_rows, out_cols, out_diffs, disjoint ? Py_True : Py_False);
done:
    PyMem_Free(a);
    PyMem_Free(b);
    PyMem_Free(ca);
    PyMem_Free(cb);
    PyMem_Free(found.items);
    Py_XDECREF(out_rows);
    Py_XDECREF(out_cols);
    Py_XDECREF(out_diffs);
    return result;
}

static int
near(double value, double limit, double eps)
{
    return fabs(value - limit) <= eps;
}

/* zones(rows, parameters) -> list of zone codes (0 outside, 1 clear, 2 focus, -1 undecided)
 *
 * parameters: (x0, reach_squared, reverse, clear_end, focus_start, focus_end,
 * clear_hw, focus_hw, curve) with curve None (straight) or (cx, cy, vx, vy,
 * radius, left, wrap, special): RegionOfInterest's precomputed tests.
 */
static PyObject *
zones(PyObject *self, PyObject *args)
{
    PyObject *rows, *curve;
    double x0, reach_squared, clear_end, focus_start, focus_end, clear_hw, focus_hw;
    int reverse;
    if (!PyArg_ParseTuple(args, "O!(ddpdddddO)", &PyList_Type, &rows, &x0, &reach_squared, &reverse, &clear_end, &focus_start,
                          &focus_end, &clear_hw, &focus_hw, &curve)) {
        return NULL;
    }
    int curved = curve != Py_None;
    double cx = 0, cy = 0, vx = 0, vy = 0, radius = 0, wrap = 0;
    int left = 0, special = 0;
    if (curved && !PyArg_ParseTuple(curve, "dddddpdp", &cx, &cy, &vx, &vy, &radius, &left, &wrap, &special)) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(rows);
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        double v[3];
        if (row_values(PyList_GET_ITEM(rows, k), v, 3) < 0) {
            Py_DECREF(out);
            return NULL;
        }
        double x = v[1], y = v[2], d = x - x0;
        long zone = 0;
        if (d * d + y * y <= reach_squared) {
            double s, offset, eps = 0.0;
            int doubt = 0;
            if (!curved) {
                s = reverse ? x0 - x : d;
                offset = fabs(y);
            }
            else if (special) {
                s = offset = 0.0;
                doubt = 1;
            }
            else {
                double ux = x - cx, uy = y - cy;
                double angle = atan2(vx * uy - vy * ux, vx * ux + vy * uy);
                if (!left) {
                    angle = -angle;
                }
                doubt = near(angle, wrap, CONFIRM * (1.0 + fabs(wrap)));
                if (angle < wrap) {
                    angle += 2.0 * 3.141592653589793; /* Python: 2 * math.pi */
                }
                double r = hypot(ux, uy);
                s = angle * radius;
                offset = fabs(r - radius);
                eps = CONFIRM * (1.0 + fabs(x) + fabs(y) + fabs(cx) + fabs(cy) + radius);
                doubt = doubt || !isfinite(s) || !isfinite(offset) || near(s, -BOUNDARY_TOLERANCE, eps) || near(s, clear_end, eps) ||
                        near(s, focus_start, eps) || near(s, focus_end, eps) || near(offset, clear_hw, eps) ||
                        near(offset, focus_hw, eps);
            }
            if (doubt) {
                zone = -1;
            }
            else if (s >= -BOUNDARY_TOLERANCE) {
                if (s <= clear_end && offset <= clear_hw) {
                    zone = 1;
                }
                else if (focus_start <= s && s <= focus_end && offset <= focus_hw) {
                    zone = 2;
                }
            }
        }
        PyObject *item = PyLong_FromLong(zone);
        if (item == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, k, item);
    }
    return out;
}

/* largest(diffs) -> ((value, at), ...) per attribute: the largest difference and the first pair having it. */
static PyObject *
largest(PyObject *self, PyObject *diffs)
{
    if (!PyList_Check(diffs) || PyList_GET_SIZE(diffs) == 0) {
        PyErr_SetString(PyExc_ValueError, "largest() needs a non-empty list of differences");
        return NULL;
    }
    double top[4];
    Py_ssize_t at[4] = {0, 0, 0, 0};
    for (Py_ssize_t k = 0; k < PyList_GET_SIZE(diffs); k++) {
        PyObject *diff = PyList_GET_ITEM(diffs, k);
        double value[4];
        if (row_values(diff, value, 4) < 0) {
            return NULL;
        }
        for (int m = 0; m < 4; m++) {
            if (k == 0 || value[m] > top[m]) {
                top[m] = value[m];
                at[m] = k;
            }
        }
    }
    return Py_BuildValue("((dn)(dn)(dn)(dn))", top[0], at[0], top[1], at[1], top[2], at[2], top[3], at[3]);
}

/* round6: a trace number to the micrometre (or microradian), as Python's round(value, 6) gives it:
 * the decimal with six places nearest the double (ties to even), read back as the nearest double.
 * One rule for every number of a trace (docs/formats.md).
 *
 * Where |value * 1e6| < 2^40 the product is within 2^-14 of the exact one, so an integer nearest
 * the product that lies more than 1e-3 from a half is the exact one's, N; and N / 1e6, one
 * correctly rounded division of exact operands, is the double nearest N * 10^-6, which is what
 * Python's strtod of those digits gives. Anything else takes Python's own digit conversion.
 * Returns -1 with a Python exception set when that conversion fails (no memory). */
static int
round6_double(double value, double *out)
{
    double scaled = value * 1e6;
    if (fabs(scaled) < 1099511627776.0 && fabs(fabs(scaled - trunc(scaled)) - 0.5) > 1e-3) {
        *out = rint(scaled) / 1e6;
        return 0;
    }
    if (!isfinite(value)) {
        *out = value;  /* nans and infinities round to themselves */
        return 0;
    }
    char *digits = PyOS_double_to_string(value, 'f', 6, 0, NULL);
    if (digits == NULL) {
        return -1;
    }
    double rounded = PyOS_string_to_double(digits, NULL, PyExc_OverflowError);
    PyMem_Free(digits);
    if (rounded == -1.0 && PyErr_Occurred()) {
        return -1;
    }
    *out = rounded;
    return 0;
}

/* round6(value) -> round(value, 6), Python's (see round6_double). */
static PyObject *
round6(PyObject *self, PyObject *arg)
{
    double value = PyFloat_AsDouble(arg);
    double rounded;
    if ((value == -1.0 && PyErr_Occurred()) || round6_double(value, &rounded) < 0) {
        return NULL;
    }
    return PyFloat_FromDouble(rounded);
}

/* pair_records(Pair, rows, cols, ids_a, ids_b, zones_a, zones_b, labels, Differences, diffs)
 *     -> tuple of Pair(ids, zones) or, when Differences is not None, Pair(ids, zones, Differences(round6(d)...)) */
static PyObject *
pair_records(PyObject *self, PyObject *args)
{
    PyObject *type, *rows, *cols, *ids_a, *ids_b, *zones_a, *zones_b, *labels, *differences = Py_None, *diffs = Py_None;
    if (!PyArg_ParseTuple(args, "OO!O!O!O!O!O!O!|OO", &type, &PyList_Type, &rows, &PyList_Type, &cols, &PyTuple_Type, &ids_a,
                          &PyTuple_Type, &ids_b, &PyList_Type, &zones_a, &PyList_Type, &zones_b, &PyTuple_Type, &labels,
                          &differences, &diffs)) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(rows);
    if (PyList_GET_SIZE(cols) != n) {
        PyErr_SetString(PyExc_ValueError, "one column per row");
        return NULL;
    }
    if (differences != Py_None && (!PyList_Check(diffs) || PyList_GET_SIZE(diffs) != n)) {
        PyErr_SetString(PyExc_ValueError, "one difference per pair");
        return NULL;
    }
    PyObject *out = PyTuple_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        Py_ssize_t i = PyLong_AsSsize_t(PyList_GET_ITEM(rows, k)), j = PyLong_AsSsize_t(PyList_GET_ITEM(cols, k));
        if (PyErr_Occurred()) {
            goto fail;
        }
        if (i < 0 || i >= PyTuple_GET_SIZE(ids_a) || i >= PyList_GET_SIZE(zones_a) || j < 0 || j >= PyTuple_GET_SIZE(ids_b) ||
            j >= PyList_GET_SIZE(zones_b)) {
            PyErr_SetString(PyExc_IndexError, "pair index out of range");
            goto fail;
        }
        Py_ssize_t za = PyLong_AsSsize_t(PyList_GET_ITEM(zones_a, i)), zb = PyLong_AsSsize_t(PyList_GET_ITEM(zones_b, j));
        if (PyErr_Occurred()) {
            goto fail;
        }
        if (za < 0 || za >= PyTuple_GET_SIZE(labels) || zb < 0 || zb >= PyTuple_GET_SIZE(labels)) {
            PyErr_SetString(PyExc_IndexError, "zone code out of range");
            goto fail;
        }
        PyObject *detail = NULL;
        if (differences != Py_None) {
            double d[4];
            if (row_values(PyList_GET_ITEM(diffs, k), d, 4) < 0) {
                goto fail;
            }
            double rounded[4];
            for (int m = 0; m < 4; m++) {
                if (round6_double(d[m], &rounded[m]) < 0) {
                    goto fail;
                }
            }
            PyObject *values = float_tuple4(rounded);
            detail = values ? PyObject_Vectorcall(differences, &PyTuple_GET_ITEM(values, 0), 4, NULL) : NULL;
            Py_XDECREF(values);
            if (detail == NULL) {
                goto fail;
            }
        }
        PyObject *ids = PyTuple_Pack(2, PyTuple_GET_ITEM(ids_a, i), PyTuple_GET_ITEM(ids_b, j));
        PyObject *zones = PyTuple_Pack(2, PyTuple_GET_ITEM(labels, za), PyTuple_GET_ITEM(labels, zb));
        PyObject *record = (ids && zones) ? PyObject_CallFunctionObjArgs(type, ids, zones, detail, NULL) : NULL;
        Py_XDECREF(ids);
        Py_XDECREF(zones);
        Py_XDECREF(detail);
        if (record == NULL) {
            goto fail;
        }
        PyTuple_SET_ITEM(out, k, record);
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

/* The rows at the evaluation time, each moved by alignment.Mover.move with (gap, dx, dy, cos, sin)
 *
 * motion: None (every object static, its distance the range), or per row
 * (vx or None, vy or None, given_distance).
 */
static PyObject *
moved_rows(PyObject *rows, PyObject *motion, double gap, double dx, double dy, double c, double s)
{
    Py_ssize_t n = PyList_GET_SIZE(rows);
    if (motion != Py_None && (!PyList_Check(motion) || PyList_GET_SIZE(motion) != n)) {
        PyErr_SetString(PyExc_TypeError, "motion must be None or a list with one entry per row");
        return NULL;
    }
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *row = PyList_GET_ITEM(rows, k);
        double v[6];
        if (row_values(row, v, 6) < 0) {
            goto fail;
        }
        double x0 = v[1], y0 = v[2], ux = x0 - dx, uy = y0 - dy;
        int given_distance = 0;
        if (motion != Py_None) {
            PyObject *entry = PyList_GET_ITEM(motion, k);
            if (!PyTuple_Check(entry) || PyTuple_GET_SIZE(entry) != 3) {
                PyErr_SetString(PyExc_TypeError, "a motion entry is (vx, vy, given_distance)");
                goto fail;
            }
            PyObject *vx = PyTuple_GET_ITEM(entry, 0), *vy = PyTuple_GET_ITEM(entry, 1);
            if ((given_distance = PyObject_IsTrue(PyTuple_GET_ITEM(entry, 2))) < 0) {
                goto fail;
            }
            if (vx != Py_None) {
                double value = PyFloat_AsDouble(vx);
                if (value == -1.0 && PyErr_Occurred()) {
                    goto fail;
                }
                ux = x0 + value * gap - dx;
            }
            if (vy != Py_None) {
                double value = PyFloat_AsDouble(vy);
                if (value == -1.0 && PyErr_Occurred()) {
                    goto fail;
                }
                uy = y0 + value * gap - dy;
            }
        }
        double x = c * ux + s * uy, y = c * uy - s * ux;
        double new_range = sqrt(x * x + y * y);
        double distance = given_distance ? v[0] + (new_range - sqrt(x0 * x0 + y0 * y0)) : new_range;
        PyObject *moved = PyTuple_New(6);
        if (moved == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, k, moved);  /* owned by out from here on, also on failure */
        double values[3] = {distance, x, y};
        for (int m = 0; m < 3; m++) {
            PyObject *item = PyFloat_FromDouble(values[m]);
            if (item == NULL) {
                goto fail;
            }
            PyTuple_SET_ITEM(moved, m, item);
        }
        for (int m = 3; m < 6; m++) {  /* width, height and confidence stay: the same objects */
            PyObject *item = PySequence_Fast_GET_ITEM(row, m);
            Py_INCREF(item);
            PyTuple_SET_ITEM(moved, m, item);
        }
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

static int
index_mask(PyObject *indices, unsigned char *mask, Py_ssize_t size)
{
    if (!PyList_Check(indices)) {
        PyErr_SetString(PyExc_TypeError, "inside objects must be a list of indices");
        return -1;
    }
    for (Py_ssize_t k = 0; k < PyList_GET_SIZE(indices); k++) {
        Py_ssize_t value = PyLong_AsSsize_t(PyList_GET_ITEM(indices, k));
        if (value == -1 && PyErr_Occurred()) {
            return -1;
        }
        if (value >= 0 && value < size) {
            mask[value] = 1;
        }
    }
    return 0;
}

/* The split of matching._best_positions_lists before its assignment, shared by conflicts() and
 * best_matching(): of the pairs (rows below n_rows_all, columns below n_cols_all), the positions of
 * those isolated at both ends (forced, in pair order), and over the other pairs' distinct rows and
 * columns (in increasing order) the n_rows x n_cols score matrix, covered * score - closeness with
 * closeness = ((d0*s0 + d1*s1) + d2*s2) + d3*s3 and covered the number of the pair's ends inside,
 * and the position of the pair at each cell (-1: none), both row-major. */
typedef struct {
    Py_ssize_t *forced, n_forced, n_rows, n_cols, *position;
    double *score;
} Split;

static void
split_free(Split *split)
{
    PyMem_Free(split->forced);
    PyMem_Free(split->position);
    PyMem_Free(split->score);
}

/* 0, or -1 with MemoryError (nothing to free then); in_a / in_b: masks of the inside rows and columns. */
static int
conflict_split(const Pair *pairs, Py_ssize_t n, Py_ssize_t n_rows_all, Py_ssize_t n_cols_all, const unsigned char *in_a,
               const unsigned char *in_b, const double *scale, double score, Split *out)
{
    *out = (Split){0};
    int status = -1;
    Py_ssize_t *degree = PyMem_Calloc((size_t)(n_rows_all + n_cols_all + 1), sizeof(Py_ssize_t));
    Py_ssize_t *at = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(n_rows_all + n_cols_all + 1));
    out->forced = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(n + 1));
    if (degree == NULL || at == NULL || out->forced == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t *col_at = at + n_rows_all;
    for (Py_ssize_t k = 0; k < n; k++) {
        degree[pairs[k].row]++;
        degree[n_rows_all + pairs[k].col]++;
    }
    for (Py_ssize_t i = 0; i < n_rows_all + n_cols_all; i++) {
        at[i] = -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        if (degree[pairs[k].row] == 1 && degree[n_rows_all + pairs[k].col] == 1) {
            out->forced[out->n_forced++] = k;
        }
        else {
            at[pairs[k].row] = col_at[pairs[k].col] = 0;
        }
    }
    for (Py_ssize_t i = 0; i < n_rows_all; i++) {
        if (at[i] == 0) {
            at[i] = out->n_rows++;
        }
    }
    for (Py_ssize_t j = 0; j < n_cols_all; j++) {
        if (col_at[j] == 0) {
            col_at[j] = out->n_cols++;
        }
    }
    Py_ssize_t cells = out->n_rows * out->n_cols;
    out->score = PyMem_Calloc((size_t)(cells + 1), sizeof(double));
    out->position = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(cells + 1));
    if (out->score == NULL || out->position == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t x = 0; x < cells; x++) {
        out->position[x] = -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        const Pair *pair = pairs + k;
        if (degree[pair->row] == 1 && degree[n_rows_all + pair->col] == 1) {
            continue;
        }
        const double *d = pair->diff;
        double closeness = ((d[0] * scale[0] + d[1] * scale[1]) + d[2] * scale[2]) + d[3] * scale[3];
        double covered = (double)(in_a[pair->row] + in_b[pair->col]);
        Py_ssize_t x = at[pair->row] * out->n_cols + col_at[pair->col];
        out->score[x] = covered * score - closeness;
        out->position[x] = k;
    }
    status = 0;
done:
    PyMem_Free(degree);
    PyMem_Free(at);
    if (status < 0) {
        split_free(out);
        *out = (Split){0};
    }
    return status;
}

/* conflicts(rows, cols, diffs, inside_a, inside_b, scale, score) -> (forced, n_rows, n_cols, scores, positions)
 *
 * conflict_split of these pairs, for matching._best_positions_lists: the
 * forced positions as a list, the score matrix and the cell positions as
 * bytes (float64, int64).
 */
static PyObject *
conflicts(PyObject *self, PyObject *args)
{
    PyObject *rows, *cols, *diffs, *inside_a, *inside_b;
    double scale[4], score;
    if (!PyArg_ParseTuple(args, "O!O!O!OO(dddd)d", &PyList_Type, &rows, &PyList_Type, &cols, &PyList_Type, &diffs, &inside_a,
                          &inside_b, &scale[0], &scale[1], &scale[2], &scale[3], &score)) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(rows);
    if (PyList_GET_SIZE(cols) != n || PyList_GET_SIZE(diffs) != n) {
        PyErr_SetString(PyExc_ValueError, "rows, cols and diffs must have one entry per pair");
        return NULL;
    }
    Py_ssize_t *r = PyMem_Malloc(sizeof(Py_ssize_t) * 2 * (n + 1)), *c = r ? r + n + 1 : NULL;
    Pair *pairs = PyMem_Malloc(sizeof(Pair) * (size_t)(n + 1));
    unsigned char *in_a = NULL;
    Split split = {0};
    PyObject *forced = NULL, *result = NULL, *scores = NULL, *positions = NULL;
    if (r == NULL || pairs == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    if (index_values(rows, r, MAX_INDEX) < 0 || index_values(cols, c, MAX_INDEX) < 0) {
        goto done;
    }
    Py_ssize_t n_rows_all = 0, n_cols_all = 0;
    for (Py_ssize_t k = 0; k < n; k++) {
        n_rows_all = r[k] + 1 > n_rows_all ? r[k] + 1 : n_rows_all;
        n_cols_all = c[k] + 1 > n_cols_all ? c[k] + 1 : n_cols_all;
        pairs[k].row = r[k];
        pairs[k].col = c[k];
        if (row_values(PyList_GET_ITEM(diffs, k), pairs[k].diff, 4) < 0) {
            goto done;
        }
    }
    if ((in_a = PyMem_Calloc((size_t)(n_rows_all + n_cols_all + 1), 1)) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    unsigned char *in_b = in_a + n_rows_all;
    if (index_mask(inside_a, in_a, n_rows_all) < 0 || index_mask(inside_b, in_b, n_cols_all) < 0 ||
        conflict_split(pairs, n, n_rows_all, n_cols_all, in_a, in_b, scale, score, &split) < 0) {
        goto done;
    }
    Py_ssize_t cells = split.n_rows * split.n_cols;
    forced = index_list(split.forced, split.n_forced);
    scores = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(double) * cells);
    positions = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(int64_t) * cells);
    if (forced == NULL || scores == NULL || positions == NULL) {
        goto done;
    }
    memcpy(PyBytes_AS_STRING(scores), split.score, sizeof(double) * (size_t)cells);
    int64_t *at = (int64_t *)PyBytes_AS_STRING(positions);
    for (Py_ssize_t x = 0; x < cells; x++) {
        at[x] = split.position[x];
    }
    result = Py_BuildValue("(OnnOO)", forced, split.n_rows, split.n_cols, scores, positions);
done:
    PyMem_Free(r);
    PyMem_Free(pairs);
    PyMem_Free(in_a);
    split_free(&split);
    Py_XDECREF(forced);
    Py_XDECREF(scores);
    Py_XDECREF(positions);
    return result;
}

/* The maximum-score assignment of a score matrix, chosen as scipy.optimize.linear_sum_assignment
 * (score, maximize=True) chooses it, which is the definition (matching._assign): Crouse's shortest
 * augmenting path method (IEEE Trans. AES 52(4), 2016, pp. 1685-1686) with scipy's conventions
 * wherever equally good choices meet, so that both pick the same one among equally good matchings.
 * The problem has no more rows than columns (a tall matrix is transposed); its costs are the negated
 * scores (as scipy 1.8 and later take them, unshifted). Each row in turn grows its path over the
 * columns not yet reached, scanned from a list that starts in reverse order and fills each gap with
 * its last entry; the nearest column wins, and among equally near ones the last free one scanned,
 * else the first scanned. Reduced costs and dual updates are the same double operations in the
 * same order. */
typedef struct {
    Py_ssize_t m, n;              /* rows and columns of the problem: m <= n */
    double *cost;                 /* m x n, row-major */
    double *u, *v, *reach;        /* row and column duals, the path length to each column */
    Py_ssize_t *path, *col_of, *row_of, *remaining;
    unsigned char *row_seen, *col_seen;
} Lsap;

/* The sink column of the shortest augmenting path from ``row`` (its length in *length), or -1. */
static Py_ssize_t
lsap_path(Lsap *p, Py_ssize_t row, double *length)
{
    Py_ssize_t n = p->n, left = n, i = row, sink = -1;
    double shortest = 0.0;
    for (Py_ssize_t k = 0; k < n; k++) {
        p->remaining[k] = n - 1 - k;
        p->reach[k] = INFINITY;
        p->col_seen[k] = 0;
    }
    memset(p->row_seen, 0, (size_t)p->m);
    while (sink < 0) {
        Py_ssize_t best = -1;
        double lowest = INFINITY;
        p->row_seen[i] = 1;
        for (Py_ssize_t k = 0; k < left; k++) {
            Py_ssize_t j = p->remaining[k];
            double reduced = ((shortest + p->cost[i * n + j]) - p->u[i]) - p->v[j];
            if (reduced < p->reach[j]) {
                p->path[j] = i;
                p->reach[j] = reduced;
            }
            if (p->reach[j] < lowest || (p->reach[j] == lowest && p->row_of[j] < 0)) {
                lowest = p->reach[j];
                best = k;
            }
        }
        if (best < 0 || lowest == INFINITY) {
            return -1;
        }
        shortest = lowest;
        Py_ssize_t j = p->remaining[best];
        if (p->row_of[j] < 0) {
            sink = j;
        }
        else {
            i = p->row_of[j];
        }
        p->col_seen[j] = 1;
        p->remaining[best] = p->remaining[--left];
    }
    *length = shortest;
    return sink;
}

/* Solve; 0, or -1 when a row has no finite path to a free column (the caller has refused NaN and -inf). */
static int
lsap_solve(Lsap *p)
{
    Py_ssize_t m = p->m, n = p->n;
    for (Py_ssize_t k = 0; k < m; k++) {
        p->u[k] = 0.0;
        p->col_of[k] = -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        p->v[k] = 0.0;
        p->path[k] = -1;
        p->row_of[k] = -1;
    }
    for (Py_ssize_t row = 0; row < m; row++) {
        double length;
        Py_ssize_t j = lsap_path(p, row, &length);
        if (j < 0) {
            return -1;
        }
        p->u[row] += length;
        for (Py_ssize_t i = 0; i < m; i++) {
            if (p->row_seen[i] && i != row) {
                p->u[i] += length - p->reach[p->col_of[i]];
            }
        }
        for (Py_ssize_t k = 0; k < n; k++) {
            if (p->col_seen[k]) {
                p->v[k] -= length - p->reach[k];
            }
        }
        for (;;) {  /* flip the path: each column on it takes the row before it */
            Py_ssize_t i = p->path[j], previous = p->col_of[i];
            p->row_of[j] = i;
            p->col_of[i] = j;
            if (i == row) {
                break;
            }
            j = previous;
        }
    }
    return 0;
}

/* The cells (row * n_cols + col) of the maximum-score assignment of an n_rows x n_cols score matrix
 * whose score is positive, in row order, into cells[] (room for min(n_rows, n_cols)); their count, or
 * -1 with ValueError for NaN or infinite scores (or no finite assignment), -2 with MemoryError. */
static Py_ssize_t
assign_cells(const double *score, Py_ssize_t n_rows, Py_ssize_t n_cols, Py_ssize_t *cells)
{
    if (n_rows == 0 || n_cols == 0) {
        return 0;
    }
    Py_ssize_t count = -2;
    Lsap p = {0};
    int transposed = n_cols < n_rows;
    p.m = transposed ? n_cols : n_rows;
    p.n = transposed ? n_rows : n_cols;
    p.cost = PyMem_Malloc(sizeof(double) * (size_t)(p.m * p.n + p.m + 2 * p.n));
    p.path = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(p.m + 3 * p.n));
    p.row_seen = PyMem_Malloc((size_t)(p.m + p.n));
    if (p.cost == NULL || p.path == NULL || p.row_seen == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    p.u = p.cost + p.m * p.n;
    p.v = p.u + p.m;
    p.reach = p.v + p.n;
    p.col_of = p.path + p.n;
    p.row_of = p.col_of + p.m;
    p.remaining = p.row_of + p.n;
    p.col_seen = p.row_seen + p.m;
    count = -1;
    for (Py_ssize_t i = 0; i < p.m; i++) {
        for (Py_ssize_t j = 0; j < p.n; j++) {
            double c = -(transposed ? score[j * n_cols + i] : score[i * n_cols + j]);
            if (c != c || c == -INFINITY) {
                PyErr_SetString(PyExc_ValueError, "the score matrix holds NaN or infinite entries");
                goto done;
            }
            p.cost[i * p.n + j] = c;
        }
    }
    if (lsap_solve(&p) < 0) {
        PyErr_SetString(PyExc_ValueError, "the score matrix has no finite assignment");
        goto done;
    }
    /* col_for_row[r]: the column of original row r, -1 if it has none (a tall matrix's extra rows). */
    Py_ssize_t *col_for_row = p.remaining;  /* free again, and n >= n_rows entries long when transposed */
    if (transposed) {
        for (Py_ssize_t r = 0; r < n_rows; r++) {
            col_for_row[r] = -1;
        }
        for (Py_ssize_t w = 0; w < p.m; w++) {
            col_for_row[p.col_of[w]] = w;
        }
    }
    else {
        col_for_row = p.col_of;
    }
    count = 0;
    for (Py_ssize_t r = 0; r < n_rows; r++) {
        Py_ssize_t c = col_for_row[r];
        if (c >= 0 && score[r * n_cols + c] > 0) {
            cells[count++] = r * n_cols + c;
        }
    }
done:
    PyMem_Free(p.cost);
    PyMem_Free(p.path);
    PyMem_Free(p.row_seen);
    return count;
}

/* assignment(scores, n_rows, n_cols) -> the cells (row * n_cols + col) of the maximum-score
 * assignment whose score is positive, in row order (matching._assign). */
static PyObject *
assignment(PyObject *self, PyObject *args)
{
    Py_buffer scores;
    Py_ssize_t n_rows, n_cols;
    if (!PyArg_ParseTuple(args, "y*nn", &scores, &n_rows, &n_cols)) {
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t *cells = NULL;
    if (n_rows < 0 || n_cols < 0 || n_rows > MAX_INDEX || n_cols > MAX_INDEX
        || (n_rows && n_cols > PY_SSIZE_T_MAX / (Py_ssize_t)sizeof(double) / n_rows)
        || scores.len != (Py_ssize_t)sizeof(double) * n_rows * n_cols) {
        PyErr_SetString(PyExc_ValueError, "scores must hold n_rows x n_cols doubles");
        goto done;
    }
    cells = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)((n_rows < n_cols ? n_rows : n_cols) + 1));
    if (cells == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t count = assign_cells((const double *)scores.buf, n_rows, n_cols, cells);
    if (count >= 0) {
        result = index_list(cells, count);
    }
done:
    PyMem_Free(cells);
    PyBuffer_Release(&scores);
    return result;
}

/* ids_of(objects) -> ["#index" or str(id), ...]: the ids of a list's objects as traces show them. */
static PyObject *
ids_of(PyObject *self, PyObject *objects)
{
    if (!PyList_Check(objects)) {
        PyErr_SetString(PyExc_TypeError, "ids_of() needs a list of objects");
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(objects);
    Field field = {name_id, NULL, -1};
    if (n > 0 && field_of((PyObject *)Py_TYPE(PyList_GET_ITEM(objects, 0)), name_id, &field) < 0) {
        return NULL;
    }
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *id = field_value(PyList_GET_ITEM(objects, k), &field);
        if (id == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        int none = id == Py_None || (PyUnicode_Check(id) && PyUnicode_GET_LENGTH(id) == 0);  /* an empty id is no id */
        PyObject *text = none ? PyUnicode_FromFormat("#%zd", k) : PyObject_Str(id);
        Py_DECREF(id);
        if (text == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, k, text);
    }
    return out;
}

static int
number_field(PyObject *object, const Field *field, double *out)
{
    PyObject *value = field_value(object, field);
    if (value == NULL) {
        return -1;
    }
    *out = PyFloat_AsDouble(value);
    Py_DECREF(value);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* place_boxes(detections, camera) -> (rows, None) or ([], k) for the first box leaving the image
 *
 * camera.CameraModel.place_all: camera is (right, bottom, tolerance, fx, fy, cx, cy, x, y, r00, r01, r02, r10, r11, r12);
 * a row is (range, x, y, width, height, confidence), the range sqrt(x*x + y*y) as for a bird's-eye object.
 */
static PyObject *
place_boxes(PyObject *self, PyObject *args)
{
    PyObject *detections;
    double right, bottom, tol, fx, fy, cx, cy, x0, y0, r00, r01, r02, r10, r11, r12;
    if (!PyArg_ParseTuple(args, "O!(ddddddddddddddd)", &PyList_Type, &detections, &right, &bottom, &tol, &fx, &fy, &cx, &cy,
                          &x0, &y0, &r00, &r01, &r02, &r10, &r11, &r12)) {
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(detections);
    PyObject *out = PyList_New(n), *box = NULL;
    if (out == NULL) {
        return NULL;
    }
    /* detection fields: box, depth, confidence; box fields: left, top, width, height */
    Field of_detection[3], of_box[4];
    PyObject *detection_names[3] = {name_box, name_depth, name_confidence};
    PyObject *box_names[4] = {name_left, name_top, name_width, name_height};
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *detection = PyList_GET_ITEM(detections, k);
        if (k == 0) {
            for (int m = 0; m < 3; m++) {
                if (field_of((PyObject *)Py_TYPE(detection), detection_names[m], &of_detection[m]) < 0) {
                    goto fail;
                }
            }
        }
        if ((box = field_value(detection, &of_detection[0])) == NULL) {
            goto fail;
        }
        if (k == 0) {
            for (int m = 0; m < 4; m++) {
                if (field_of((PyObject *)Py_TYPE(box), box_names[m], &of_box[m]) < 0) {
                    goto fail;
                }
            }
        }
        double left, top, width, height, d;
        if (number_field(box, &of_box[0], &left) < 0 || number_field(box, &of_box[1], &top) < 0 ||
            number_field(box, &of_box[2], &width) < 0 || number_field(box, &of_box[3], &height) < 0 ||
            number_field(detection, &of_detection[1], &d) < 0) {
            goto fail;
        }
        Py_CLEAR(box);
        if (left < -tol || top < -tol || left + width > right || top + height > bottom) {
            Py_DECREF(out);
            return Py_BuildValue("([]n)", k);
        }
        double a = (left + width / 2 - cx) / fx;
        double b = (top + height / 2 - cy) / fy;
        double x = x0 + d * (r00 - r01 * a - r02 * b), y = y0 + d * (r10 - r11 * a - r12 * b);
        double values[5] = {sqrt(x * x + y * y), x, y, width * d / fx, height * d / fy};
        PyObject *row = PyTuple_New(6);
        if (row == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, k, row);  /* owned by out from here on, also on failure */
        for (int m = 0; m < 5; m++) {
            PyObject *item = PyFloat_FromDouble(values[m]);
            if (item == NULL) {
                goto fail;
            }
            PyTuple_SET_ITEM(row, m, item);
        }
        PyObject *confidence = field_value(detection, &of_detection[2]);
        if (confidence == NULL) {
            goto fail;
        }
        PyTuple_SET_ITEM(row, 5, confidence);
    }
    return Py_BuildValue("(NO)", out, Py_None);
fail:
    Py_XDECREF(box);
    Py_DECREF(out);
    return NULL;
}

/* A stamp in integer nanoseconds (a C long where it has 64 bits: no byte-array conversion). */
static long long
as_ns(PyObject *value)
{
#if LONG_MAX >= 9223372036854775807L
    return PyLong_AsLong(value);
#else
    return PyLong_AsLongLong(value);
#endif
}

/* The stamp of ego state k of [(t_ns, speed, yaw rate), ...], or its speed and yaw rate. */
static int
state_at(PyObject *states, Py_ssize_t k, long long *stamp, double *speed, double *rate)
{
    PyObject *state = PyList_GET_ITEM(states, k);
    if (!PyTuple_Check(state) || PyTuple_GET_SIZE(state) != 3) {
        PyErr_SetString(PyExc_TypeError, "an ego state is (t_ns, speed, yaw rate)");
        return -1;
    }
    if (stamp != NULL) {
        *stamp = as_ns(PyTuple_GET_ITEM(state, 0));
    }
    if (speed != NULL) {
        *speed = PyFloat_AsDouble(PyTuple_GET_ITEM(state, 1));
        *rate = PyFloat_AsDouble(PyTuple_GET_ITEM(state, 2));
    }
    return PyErr_Occurred() ? -1 : 0;
}

/* The vehicle's motion from t0 to t1 over its ego states in time order (alignment.EgoHistory.shift),
 * reading only the states in force over the gap. */
static int
ego_motion(PyObject *states, long long t0, long long t1, double straight_turn, double *dx, double *dy, double *dyaw)
{
    Py_ssize_t n = PyList_GET_SIZE(states);
    if (n == 0 || t1 <= t0) {
        PyErr_SetString(PyExc_ValueError, "the motion over a gap needs an ego state and t0_ns < t1_ns");
        return -1;
    }
    Py_ssize_t last = n - 1, k = last;  /* the state in force at t0 (else the first one known), from the newest */
    long long stamp;
    if (state_at(states, k, &stamp, NULL, NULL) < 0) {
        return -1;
    }
    while (k > 0 && stamp > t0) {
        if (state_at(states, --k, &stamp, NULL, NULL) < 0) {
            return -1;
        }
    }
    double v, w, x = 0.0, y = 0.0, yaw = 0.0;
    long long next = 0;  /* the stamp of state k + 1, when there is one */
    if (state_at(states, k, NULL, &v, &w) < 0 || (k < last && state_at(states, k + 1, &next, NULL, NULL) < 0)) {
        return -1;
    }
    long long t = t0;
    while (t < t1) {
        while (k < last && next <= t) {
            k++;
            if (state_at(states, k, NULL, &v, &w) < 0 || (k < last && state_at(states, k + 1, &next, NULL, NULL) < 0)) {
                return -1;
            }
        }
        long long end = (k < last && next < t1) ? next : t1;
        double dt = (double)(end - t) / 1e9;
        double turn = w * dt, sx, sy;
        if (fabs(turn) < straight_turn) {
            sx = v * dt;
            sy = 0.0;
        }
        else {
            sx = v / w * sin(turn);
            sy = v / w * (1.0 - cos(turn));
        }
        double c = cos(yaw), s = sin(yaw);
        x += c * sx - s * sy;
        y += s * sx + c * sy;
        yaw += turn;
        t = end;
    }
    *dx = x;
    *dy = y;
    *dyaw = yaw;
    return 0;
}

/* shift(states, t0_ns, t1_ns, straight_turn) -> (dx, dy, dyaw): alignment.EgoHistory.shift over its states
 * [(t_ns, speed, yaw rate), ...] in time order (at least one), for t0_ns < t1_ns. */
static PyObject *
shift(PyObject *self, PyObject *args)
{
    PyObject *states;
    long long t0, t1;
    double straight_turn, x, y, yaw;
    if (!PyArg_ParseTuple(args, "O!LLd", &PyList_Type, &states, &t0, &t1, &straight_turn)) {
        return NULL;
    }
    if (ego_motion(states, t0, t1, straight_turn, &x, &y, &yaw) < 0) {
        return NULL;
    }
    return Py_BuildValue("(ddd)", x, y, yaw);
}

/* align(states, t0_ns, t1_ns, straight_turn, rows, motion) -> (dx, dy, dyaw, moved rows):
 * alignment.EgoHistory.moved, the shift and then the rows moved with its Mover's parameters. */
static PyObject *
align(PyObject *self, PyObject *args)
{
    PyObject *states, *rows, *motion;
    long long t0, t1;
    double straight_turn, x, y, yaw;
    if (!PyArg_ParseTuple(args, "O!LLdO!O", &PyList_Type, &states, &t0, &t1, &straight_turn, &PyList_Type, &rows, &motion)) {
        return NULL;
    }
    if (ego_motion(states, t0, t1, straight_turn, &x, &y, &yaw) < 0) {
        return NULL;
    }
    PyObject *moved = moved_rows(rows, motion, (double)(t1 - t0) / 1e9, x, y, cos(yaw), sin(yaw));
    if (moved == NULL) {
        return NULL;
    }
    return Py_BuildValue("(dddN)", x, y, yaw, moved);
}

/* The inside objects (nonzero zone) and the kept objects outside of a list's kept objects. */
static int
split_kept(PyObject *kept, PyObject *zones, Py_ssize_t n, Py_ssize_t *all, Py_ssize_t *inside, Py_ssize_t *n_inside,
           Py_ssize_t *outside, Py_ssize_t *n_outside)
{
    if (PyList_GET_SIZE(zones) != n) {
        PyErr_SetString(PyExc_ValueError, "one zone per row");
        return -1;
    }
    if (index_values(kept, all, n) < 0) {
        return -1;
    }
    *n_inside = *n_outside = 0;
    for (Py_ssize_t k = 0; k < PyList_GET_SIZE(kept); k++) {
        long zone = PyLong_AsLong(PyList_GET_ITEM(zones, all[k]));
        if (zone == -1 && PyErr_Occurred()) {
            return -1;
        }
        if (zone) {
            inside[(*n_inside)++] = all[k];
        }
        else {
            outside[(*n_outside)++] = all[k];
        }
    }
    return 0;
}

static PyObject *
index_list(const Py_ssize_t *values, Py_ssize_t n)
{
    PyObject *out = PyList_New(n);
    for (Py_ssize_t k = 0; out != NULL && k < n; k++) {
        PyObject *item = PyLong_FromSsize_t(values[k]);
        if (item == NULL) {
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, k, item);
    }
    return out;
}

/* The label of zone code z (a borrowed reference), or NULL with IndexError. */
static PyObject *
zone_label(PyObject *zones, Py_ssize_t k, PyObject *labels)
{
    Py_ssize_t z = PyLong_AsSsize_t(PyList_GET_ITEM(zones, k));
    if (z == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (z < 0 || z >= PyTuple_GET_SIZE(labels)) {
        PyErr_SetString(PyExc_IndexError, "zone code out of range");
        return NULL;
    }
    return PyTuple_GET_ITEM(labels, z);
}

/* The lean record of a consistent comparison over its matched pairs, in row order (matching.decide):
 * Comparison(sources, inside, pairs as Pair(ids, zones), the largest difference per attribute, ()). */
static PyObject *
green_record(const PairBuffer *found, PyObject *green, PyObject *zones_a, PyObject *zones_b, Py_ssize_t n_inside_a,
             Py_ssize_t n_inside_b)
{
    PyObject *comparison_type, *pair_type, *largest_type, *sources, *ids_a, *ids_b, *labels, *attributes, *limits, *lines;
    PyObject *scale, *score;
    if (!PyArg_ParseTuple(green, "OOOO!O!O!O!O!O!O!OO", &comparison_type, &pair_type, &largest_type, &PyTuple_Type, &sources,
                          &PyTuple_Type, &ids_a, &PyTuple_Type, &ids_b, &PyTuple_Type, &labels, &PyTuple_Type, &attributes,
                          &PyTuple_Type, &limits, &PyTuple_Type, &lines, &scale, &score)) {
        return NULL;
    }
    if (PyTuple_GET_SIZE(attributes) != 4 || PyTuple_GET_SIZE(limits) != 4 || PyTuple_GET_SIZE(lines) != 4) {
        PyErr_SetString(PyExc_ValueError, "four attributes, limits and spec lines");
        return NULL;
    }
    if (PyTuple_GET_SIZE(ids_a) != PyList_GET_SIZE(zones_a) || PyTuple_GET_SIZE(ids_b) != PyList_GET_SIZE(zones_b)) {
        PyErr_SetString(PyExc_ValueError, "one id per row");
        return NULL;
    }
    PyObject *records = PyTuple_New(found->size), *tops = PyTuple_New(found->size ? 4 : 0), *inside = NULL, *result = NULL;
    if (records == NULL || tops == NULL) {
        goto done;
    }
    double top[4] = {0, 0, 0, 0};
    Py_ssize_t at[4] = {0, 0, 0, 0};
    for (Py_ssize_t k = 0; k < found->size; k++) {
        const Pair *pair = found->items + k;
        for (int m = 0; m < 4; m++) {
            if (k == 0 || pair->diff[m] > top[m]) {
                top[m] = pair->diff[m];
                at[m] = k;
            }
        }
        PyObject *label_a = zone_label(zones_a, pair->row, labels), *label_b = label_a ? zone_label(zones_b, pair->col, labels) : NULL;
        if (label_b == NULL) {
            goto done;
        }
        PyObject *ids = PyTuple_Pack(2, PyTuple_GET_ITEM(ids_a, pair->row), PyTuple_GET_ITEM(ids_b, pair->col));
        PyObject *zones = PyTuple_Pack(2, label_a, label_b);
        PyObject *record = (ids && zones) ? PyObject_CallFunctionObjArgs(pair_type, ids, zones, NULL) : NULL;
        Py_XDECREF(ids);
        Py_XDECREF(zones);
        if (record == NULL) {
            goto done;
        }
        PyTuple_SET_ITEM(records, k, record);
    }
    for (int m = 0; found->size && m < 4; m++) {
        const Pair *pair = found->items + at[m];
        double rounded;
        if (round6_double(top[m], &rounded) < 0) {
            goto done;
        }
        PyObject *value = PyFloat_FromDouble(rounded);
        PyObject *ids = PyTuple_Pack(2, PyTuple_GET_ITEM(ids_a, pair->row), PyTuple_GET_ITEM(ids_b, pair->col));
        PyObject *record = (value && ids) ? PyObject_CallFunctionObjArgs(largest_type, PyTuple_GET_ITEM(attributes, m), value,
                                                                         PyTuple_GET_ITEM(limits, m), PyTuple_GET_ITEM(lines, m), ids, NULL)
                                          : NULL;
        Py_XDECREF(value);
        Py_XDECREF(ids);
        if (record == NULL) {
            goto done;
        }
        PyTuple_SET_ITEM(tops, m, record);
    }
    inside = Py_BuildValue("(nn)", n_inside_a, n_inside_b);
    if (inside != NULL) {
        result = PyObject_CallFunctionObjArgs(comparison_type, sources, inside, records, tops, empty_tuple, NULL);
    }
done:
    Py_XDECREF(records);
    Py_XDECREF(tops);
    Py_XDECREF(inside);
    return result;
}

/* The pairs of a best matching over found (sorted, not disjoint), in row order, into chosen, and
 * their positions in found as a new list (matching._matched with _best_positions_lists): the
 * forced pairs of conflict_split and the exact assignment of its score matrix. in_a / in_b: the
 * inside objects of each list. 0, -1 with an exception set. */
static int
best_matching(const PairBuffer *found, Py_ssize_t na, Py_ssize_t nb, const Py_ssize_t *in_a, Py_ssize_t n_in_a,
              const Py_ssize_t *in_b, Py_ssize_t n_in_b, const double *scale, double score, PairBuffer *chosen,
              PyObject **positions)
{
    Py_ssize_t n = found->size;
    unsigned char *inside = PyMem_Calloc((size_t)(na + nb + 1), 1);
    Py_ssize_t *row_pair = PyMem_Calloc((size_t)(na + 1), sizeof(Py_ssize_t)); /* 1 + the pair chosen for each row */
    Py_ssize_t *cells = NULL, *picked = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(n + 1));
    Split split = {0};
    int status = -1;
    if (inside == NULL || row_pair == NULL || picked == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t k = 0; k < n_in_a; k++) {
        inside[in_a[k]] = 1;
    }
    for (Py_ssize_t k = 0; k < n_in_b; k++) {
        inside[na + in_b[k]] = 1;
    }
    if (conflict_split(found->items, n, na, nb, inside, inside + na, scale, score, &split) < 0) {
        goto done;
    }
    cells = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)((split.n_rows < split.n_cols ? split.n_rows : split.n_cols) + 1));
    if (cells == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t count = assign_cells(split.score, split.n_rows, split.n_cols, cells);
    if (count < 0) {
        goto done;
    }
    /* in row order: each row occurs once in a matching */
    for (Py_ssize_t k = 0; k < split.n_forced; k++) {
        row_pair[found->items[split.forced[k]].row] = split.forced[k] + 1;
    }
    for (Py_ssize_t k = 0; k < count; k++) {
        Py_ssize_t pair = split.position[cells[k]];
        row_pair[found->items[pair].row] = pair + 1;
    }
    Py_ssize_t n_picked = 0;
    for (Py_ssize_t i = 0; i < na; i++) {
        if (row_pair[i]) {
            picked[n_picked++] = row_pair[i] - 1;
            if (push(chosen, found->items[row_pair[i] - 1]) < 0) {
                goto done;
            }
        }
    }
    if ((*positions = index_list(picked, n_picked)) == NULL) {
        goto done;
    }
    status = 0;
done:
    PyMem_Free(inside);
    PyMem_Free(row_pair);
    PyMem_Free(cells);
    PyMem_Free(picked);
    split_free(&split);
    return status;
}

/* comparison(rows_a, codes_a, zones_a, kept_a, rows_b, codes_b, zones_b, kept_b, limits, same_class, max_candidates, green)
 *
 * matching.compare on the compiled pair loop. The inside objects are the kept
 * ones with a nonzero zone; the blocks inside-A x kept-B and, when B has
 * inside objects, kept-A outside x inside-B (pairs() on them). Returns
 * - None when the blocks hold more than max_candidates candidate pairs;
 * - with green (a tuple, see green_record, ending with the closeness scale and the cover score of
 *   best_matching) and every inside object of both lists matched, by the forced matching or
 *   else by a best one: the consistent comparison's lean record;
 * - else (inside_a, inside_b, rows, cols, diffs, disjoint, matched), for decide(); matched: the
 *   positions of the best matching's pairs in row order where it was computed here, else None.
 */
static PyObject *
comparison(PyObject *self, PyObject *args)
{
    PyObject *rows_a, *codes_a, *zones_a, *kept_a, *rows_b, *codes_b, *zones_b, *kept_b, *green;
    double limit[4];
    int same_class;
    Py_ssize_t max_candidates;
    if (!PyArg_ParseTuple(args, "O!O!O!O!O!O!O!O!(dddd)pnO", &PyList_Type, &rows_a, &PyList_Type, &codes_a, &PyList_Type,
                          &zones_a, &PyList_Type, &kept_a, &PyList_Type, &rows_b, &PyList_Type, &codes_b, &PyList_Type,
                          &zones_b, &PyList_Type, &kept_b, &limit[0], &limit[1], &limit[2], &limit[3], &same_class,
                          &max_candidates, &green)) {
        return NULL;
    }
    Py_ssize_t na, nb, nka = PyList_GET_SIZE(kept_a), nkb = PyList_GET_SIZE(kept_b);
    double *a = NULL, *b = NULL;
    long *ca = NULL, *cb = NULL;
    Py_ssize_t *index = NULL;
    PairBuffer found = {NULL, 0, 0}, chosen = {NULL, 0, 0};
    PyObject *out_rows = NULL, *out_cols = NULL, *out_diffs = NULL, *inside_a = NULL, *inside_b = NULL, *result = NULL;
    PyObject *positions = NULL; /* the best matching's pairs, when computed */

    if ((a = rows_matrix(rows_a, &na)) == NULL || (b = rows_matrix(rows_b, &nb)) == NULL) {
        goto done;
    }
    if (same_class && ((ca = codes_array(codes_a, na)) == NULL || (cb = codes_array(codes_b, nb)) == NULL)) {
        goto done;
    }
    if (nka > na || nkb > nb) {
        PyErr_SetString(PyExc_ValueError, "more kept objects than rows");
        goto done;
    }
    index = PyMem_Malloc(sizeof(Py_ssize_t) * (3 * nka + 3 * nkb + 1));
    if (index == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t *all_a = index, *in_a = all_a + nka, *out_a = in_a + nka, *all_b = out_a + nka, *in_b = all_b + nkb, *out_b = in_b + nkb;
    Py_ssize_t n_in_a, n_out_a, n_in_b, n_out_b;
    if (split_kept(kept_a, zones_a, na, all_a, in_a, &n_in_a, out_a, &n_out_a) < 0 ||
        split_kept(kept_b, zones_b, nb, all_b, in_b, &n_in_b, out_b, &n_out_b) < 0) {
        goto done;
    }
    if (!n_in_b) {
        n_out_a = 0; /* the outside objects of A matter only as partners of inside objects of B */
    }
    if ((double)n_in_a * nkb + (double)n_out_a * n_in_b > (double)max_candidates) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    if (block_of(a, ca, b, cb, in_a, n_in_a, all_b, nkb, limit, same_class, &found) < 0 ||
        block_of(a, ca, b, cb, out_a, n_out_a, in_b, n_in_b, limit, same_class, &found) < 0) {
        goto done;
    }
    int disjoint = sort_pairs(&found, na, nb);
    if (disjoint < 0) {
        goto done;
    }
    if (green != Py_None) {
        /* the matching: the pairs themselves when forced, else a best one; it covers an object exactly
         * when the object is an end of one of its pairs */
        const PairBuffer *matched = &found;
        if (!disjoint) {
            double scale[4], score;
            if (!PyTuple_Check(green) || PyTuple_GET_SIZE(green) != 12 ||
                !PyArg_ParseTuple(PyTuple_GET_ITEM(green, 10), "dddd", &scale[0], &scale[1], &scale[2], &scale[3]) ||
                ((score = PyFloat_AsDouble(PyTuple_GET_ITEM(green, 11))) == -1.0 && PyErr_Occurred())) {
                if (!PyErr_Occurred()) {
                    PyErr_SetString(PyExc_TypeError, "green: the record's types and labels, the tie-break scale and the cover score");
                }
                goto done;
            }
            if (best_matching(&found, na, nb, in_a, n_in_a, in_b, n_in_b, scale, score, &chosen, &positions) < 0) {
                goto done;
            }
            matched = &chosen;
        }
        Py_ssize_t covered_a = 0, covered_b = 0;
        for (Py_ssize_t k = 0; k < matched->size; k++) {
            covered_a += PyLong_AsLong(PyList_GET_ITEM(zones_a, matched->items[k].row)) != 0;
            covered_b += PyLong_AsLong(PyList_GET_ITEM(zones_b, matched->items[k].col)) != 0;
        }
        if (covered_a == n_in_a && covered_b == n_in_b) {
            result = green_record(matched, green, zones_a, zones_b, n_in_a, n_in_b);
            goto done;
        }
    }
    if (pair_lists(&found, &out_rows, &out_cols, &out_diffs) < 0 || (inside_a = index_list(in_a, n_in_a)) == NULL ||
        (inside_b = index_list(in_b, n_in_b)) == NULL) {
        goto done;
    }
    result = PyTuple_Pack(7, inside_a, inside_b, out_rows, out_cols, out_diffs, disjoint ? Py_True : Py_False,
                          positions != NULL ? positions : Py_None);
done:
    PyMem_Free(a);
    PyMem_Free(b);
    PyMem_Free(ca);
    PyMem_Free(cb);
    PyMem_Free(index);
    PyMem_Free(found.items);
    PyMem_Free(chosen.items);
    Py_XDECREF(positions);
    Py_XDECREF(out_rows);
    Py_XDECREF(out_cols);
    Py_XDECREF(out_diffs);
    Py_XDECREF(inside_a);
    Py_XDECREF(inside_b);
    return result;
}

/* ---------------------------------------------------------------------------------------------
 * The point-based temporal automata (rvmon.temporal.stepping), stepped in C.
 *
 * temporal_kernel(program) builds one network from the nodes that kernels.native_program lists,
 * children first: (kind, a, b, signal, comparison, constant, low, high). Its step(ns, values) is
 * one update_ns of the closures: every signal is read and tested first, and a valuation the
 * Python check would refuse (a missing signal, a wrong type, NaN) returns None with no state
 * changed, so FormulaMonitor raises its own error; a time outside 64 bits raises OverflowError
 * (the caller then goes on with the closures). state() hands every automaton's state back in
 * the operators' Python form (explain, state_key). Window bounds are kept in 128 bits: t + b
 * never overflows.
 */
#ifdef __SIZEOF_INT128__
typedef __int128 wide;

enum {
    T_ATOM, T_COMPARE, T_CONST, T_NOT, T_AND, T_OR, T_IMPLIES, T_PREV,
    T_ONCE_EVER, T_ONCE_SINCE, T_ONCE_WINDOW, T_HISTORICALLY_EVER, T_HISTORICALLY_WINDOW, T_SINCE, T_KINDS
};

typedef struct {
    wide lo, hi;
    int open;  /* hi is None: unbounded */
    long long first, last;  /* the first and latest instant that produced the window */
} Window;

typedef struct {
    Window *items;
    Py_ssize_t head, count, capacity;
} Windows;

typedef struct {
    int kind, a, b, comparison, fast;  /* fast: a float signal compares with constant_value in C */
    PyObject *signal, *constant;
    double constant_value;
    long long low, high;
    int high_none;
    char value, inner, seen, previous, has_last;  /* inner: historically's failure once (its OnceOp value) */
    long long last;
    Windows windows;
} TNode;

typedef struct {
    PyObject_HEAD
    Py_ssize_t n;
    TNode *nodes;
    char *read;  /* the signals' truth values of the current instant, before any state changes */
} TemporalKernel;

static void
windows_clear(Windows *w)
{
    w->head = w->count = 0;
}

static Window *
window_at(const Windows *w, Py_ssize_t k)
{
    return &w->items[(w->head + k) % w->capacity];
}

/* _Windows.add: [lo, hi] (open: unbounded) produced at tau; merges into the last window it touches. */
static int
windows_add(Windows *w, wide lo, wide hi, int open, long long tau)
{
    if (w->count) {
        Window *last = window_at(w, w->count - 1);
        if (last->open || lo <= last->hi + 1) {
            if (!last->open) {
                if (open) {
                    last->open = 1;
                }
                else if (hi > last->hi) {
                    last->hi = hi;
                }
            }
            last->last = tau;
            return 0;
        }
    }
    if (w->count == w->capacity) {
        Py_ssize_t capacity = w->capacity ? 2 * w->capacity : 8;
        Window *items = PyMem_Malloc(capacity * sizeof(Window));
        if (items == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        for (Py_ssize_t k = 0; k < w->count; k++) {
            items[k] = *window_at(w, k);
        }
        PyMem_Free(w->items);
        w->items = items;
        w->capacity = capacity;
        w->head = 0;
    }
    Window *slot = &w->items[(w->head + w->count) % w->capacity];
    slot->lo = lo;
    slot->hi = hi;
    slot->open = open;
    slot->first = slot->last = tau;
    w->count++;
    return 0;
}

/* _Windows.holds: drops the windows that ended before t; whether the first one has begun. */
static char
windows_hold(Windows *w, long long t)
{
    while (w->count && !w->items[w->head].open && w->items[w->head].hi < t) {
        w->head = (w->head + 1) % w->capacity;
        w->count--;
    }
    return w->count && w->items[w->head].lo <= t;
}

static void
temporal_dealloc(TemporalKernel *self)
{
    for (Py_ssize_t k = 0; k < self->n; k++) {
        Py_XDECREF(self->nodes[k].signal);
        Py_XDECREF(self->nodes[k].constant);
        PyMem_Free(self->nodes[k].windows.items);
    }
    PyMem_Free(self->nodes);
    PyMem_Free(self->read);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static void
temporal_clear_state(TemporalKernel *self)
{
    for (Py_ssize_t k = 0; k < self->n; k++) {
        TNode *node = &self->nodes[k];
        node->value = node->inner = node->seen = node->previous = node->has_last = 0;
        node->last = 0;
        windows_clear(&node->windows);
    }
}

/* The truth value of one signal, or -1 where the Python check refuses the value (no exception), or -2 on an error. */
static int
read_signal(const TNode *node, PyObject *values)
{
    PyObject *value;
    if (PyDict_CheckExact(values)) {
        value = PyDict_GetItemWithError(values, node->signal);
        if (value == NULL) {
            return PyErr_Occurred() ? -2 : -1;
        }
        Py_INCREF(value);
    }
    else {
        value = PyObject_GetItem(values, node->signal);
        if (value == NULL) {
            PyErr_Clear();  /* the Python check reads it again and raises what it raises */
            return -1;
        }
    }
    int result;
    if (node->kind == T_ATOM) {
        result = value == Py_True ? 1 : value == Py_False ? 0 : -1;
    }
    else if (PyFloat_Check(value)) {
        double x = PyFloat_AS_DOUBLE(value);
        if (x != x) {
            result = -1;
        }
        else if (node->fast && PyFloat_CheckExact(value)) {
            double c = node->constant_value;
            switch (node->comparison) {
            case Py_LT: result = x < c; break;
            case Py_LE: result = x <= c; break;
            case Py_GT: result = x > c; break;
            case Py_GE: result = x >= c; break;
            case Py_EQ: result = x == c; break;
            default: result = x != c; break;
            }
        }
        else {
            result = PyObject_RichCompareBool(value, node->constant, node->comparison);
            if (result < 0) {
                result = -2;
            }
        }
    }
    else if (PyLong_Check(value) && !PyBool_Check(value)) {  /* Python's exact int-float comparison */
        result = PyObject_RichCompareBool(value, node->constant, node->comparison);
        if (result < 0) {
            result = -2;
        }
    }
    else {
        result = -1;
    }
    Py_DECREF(value);
    return result;
}

static PyObject *
temporal_step(TemporalKernel *self, PyObject *args)
{
    long long t;
    PyObject *values;
    if (!PyArg_ParseTuple(args, "LO", &t, &values)) {
        return NULL;
    }
    for (Py_ssize_t k = 0; k < self->n; k++) {  /* every input first: a bad valuation changes nothing */
        TNode *node = &self->nodes[k];
        if (node->kind == T_ATOM || node->kind == T_COMPARE) {
            int truth = read_signal(node, values);
            if (truth == -2) {
                return NULL;
            }
            if (truth == -1) {
                Py_RETURN_NONE;
            }
            self->read[k] = (char)truth;
        }
    }
    TNode *nodes = self->nodes;
    for (Py_ssize_t k = 0; k < self->n; k++) {
        TNode *node = &nodes[k];
        char a = node->a >= 0 ? nodes[node->a].value : 0, b = node->b >= 0 ? nodes[node->b].value : 0;
        switch (node->kind) {
        case T_ATOM:
        case T_COMPARE:
            node->value = self->read[k];
            break;
        case T_CONST:
            node->value = node->constant == Py_True;
            break;
        case T_NOT:
            node->value = !a;
            break;
        case T_AND:
            node->value = a && b;
            break;
        case T_OR:
            node->value = a || b;
            break;
        case T_IMPLIES:
            node->value = !a || b;
            break;
        case T_PREV:
            node->value = node->seen && node->previous;
            node->seen = 1;
            node->previous = a;
            break;
        case T_ONCE_EVER:
            if (a) {
                node->last = t;
                node->has_last = 1;
            }
            node->value = node->has_last;
            break;
        case T_ONCE_SINCE:
            if (a && !node->has_last) {
                node->last = t;
                node->has_last = 1;
            }
            node->value = node->has_last && (wide)t - node->last >= node->low;
            break;
        case T_ONCE_WINDOW:
            if (a && windows_add(&node->windows, (wide)t + node->low, (wide)t + node->high, 0, t) < 0) {
                return NULL;
            }
            node->value = windows_hold(&node->windows, t);
            break;
        case T_HISTORICALLY_EVER:
            if (!a && (node->low == 0 || !node->has_last)) {
                node->last = t;
                node->has_last = 1;
            }
            node->inner = node->has_last && (wide)t - node->last >= node->low;
            node->value = !node->inner;
            break;
        case T_HISTORICALLY_WINDOW:
            if (!a && windows_add(&node->windows, (wide)t + node->low, (wide)t + node->high, 0, t) < 0) {
                return NULL;
            }
            node->inner = windows_hold(&node->windows, t);
            node->value = !node->inner;
            break;
        case T_SINCE:
            if (!a) {
                windows_clear(&node->windows);
            }
            if (b && windows_add(&node->windows, (wide)t + node->low, node->high_none ? 0 : (wide)t + node->high, node->high_none, t) < 0) {
                return NULL;
            }
            node->value = windows_hold(&node->windows, t);
            break;
        }
    }
    return PyBool_FromLong(nodes[self->n - 1].value);
}

static PyObject *
temporal_reset(TemporalKernel *self, PyObject *unused)
{
    temporal_clear_state(self);
    Py_RETURN_NONE;
}

static PyObject *
wide_to_long(wide value)
{
    if (value >= LLONG_MIN && value <= LLONG_MAX) {
        return PyLong_FromLongLong((long long)value);
    }
    PyObject *high = PyLong_FromLongLong((long long)(value >> 64)), *shift = PyLong_FromLong(64);
    PyObject *low = PyLong_FromUnsignedLongLong((unsigned long long)(value & 0xFFFFFFFFFFFFFFFFULL));
    PyObject *shifted = high && shift ? PyNumber_Lshift(high, shift) : NULL;
    PyObject *out = shifted && low ? PyNumber_Or(shifted, low) : NULL;
    Py_XDECREF(high);
    Py_XDECREF(shift);
    Py_XDECREF(low);
    Py_XDECREF(shifted);
    return out;
}

/* Per node (value, inner value, seen, previous, last instant or None, windows as [lo, hi or None, first, last]). */
static PyObject *
temporal_state(TemporalKernel *self, PyObject *unused)
{
    PyObject *out = PyList_New(self->n);
    for (Py_ssize_t k = 0; out != NULL && k < self->n; k++) {
        TNode *node = &self->nodes[k];
        PyObject *windows = PyList_New(node->windows.count);
        for (Py_ssize_t m = 0; windows != NULL && m < node->windows.count; m++) {
            Window *w = window_at(&node->windows, m);
            PyObject *item = Py_BuildValue("[NNLL]", wide_to_long(w->lo), w->open ? Py_NewRef(Py_None) : wide_to_long(w->hi), w->first, w->last);
            if (item == NULL) {
                Py_CLEAR(windows);
                break;
            }
            PyList_SET_ITEM(windows, m, item);
        }
        PyObject *last = node->has_last ? PyLong_FromLongLong(node->last) : Py_NewRef(Py_None);
        PyObject *entry = windows && last ? Py_BuildValue("(NNNNNN)", PyBool_FromLong(node->value), PyBool_FromLong(node->inner),
                                                          PyBool_FromLong(node->seen), PyBool_FromLong(node->previous), last, windows)
                                          : NULL;
        if (entry == NULL) {
            if (!windows || !last) {
                Py_XDECREF(windows);
                Py_XDECREF(last);
            }
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, k, entry);
    }
    return out;
}

static PyMethodDef temporal_methods[] = {
    {"step", (PyCFunction)temporal_step, METH_VARARGS, "One instant: FormulaMonitor.update_ns's closures (None: a valuation to refuse)."},
    {"reset", (PyCFunction)temporal_reset, METH_NOARGS, "Back to the empty trace."},
    {"state", (PyCFunction)temporal_state, METH_NOARGS, "Every automaton's state, in the operators' Python form."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject TemporalKernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "rvmon.kernel._native.TemporalKernel",
    .tp_basicsize = sizeof(TemporalKernel),
    .tp_dealloc = (destructor)temporal_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A temporal formula's automata, stepped in C (temporal_kernel).",
    .tp_methods = temporal_methods,
};

static int
parse_node(PyObject *spec, TNode *node, Py_ssize_t k)
{
    PyObject *signal, *constant, *low, *high;
    if (!PyTuple_Check(spec)) {
        PyErr_SetString(PyExc_TypeError, "a temporal node is a tuple");
        return -1;
    }
    if (!PyArg_ParseTuple(spec, "iiiOiOOO", &node->kind, &node->a, &node->b, &signal, &node->comparison, &constant, &low, &high)) {
        return -1;
    }
    if (node->kind < 0 || node->kind >= T_KINDS || node->a >= k || node->b >= k || node->comparison < Py_LT || node->comparison > Py_GE) {
        PyErr_SetString(PyExc_ValueError, "a temporal node refers to a later node or has no known kind");
        return -1;
    }
    int needs_a = node->kind != T_ATOM && node->kind != T_COMPARE && node->kind != T_CONST;
    int needs_b = node->kind == T_AND || node->kind == T_OR || node->kind == T_IMPLIES || node->kind == T_SINCE;
    if ((needs_a && node->a < 0) || (needs_b && node->b < 0)) {
        PyErr_SetString(PyExc_ValueError, "a temporal node lacks an input");
        return -1;
    }
    if (node->kind == T_ATOM || node->kind == T_COMPARE) {
        if (!PyUnicode_Check(signal)) {
            PyErr_SetString(PyExc_TypeError, "a signal name is a string");
            return -1;
        }
        node->signal = Py_NewRef(signal);
    }
    node->constant = Py_NewRef(constant);
    if (node->kind == T_COMPARE) {
        if (PyFloat_CheckExact(constant)) {
            node->constant_value = PyFloat_AS_DOUBLE(constant);
            node->fast = node->constant_value == node->constant_value;
        }
        else if (PyLong_CheckExact(constant)) {  /* an int constant compares exactly as a double up to 2^53 */
            int overflow;
            long long c = PyLong_AsLongLongAndOverflow(constant, &overflow);
            if (c == -1 && PyErr_Occurred()) {
                return -1;
            }
            node->fast = !overflow && c >= -(1LL << 53) && c <= (1LL << 53);
            node->constant_value = (double)c;
        }
    }
    node->low = PyLong_AsLongLong(low);
    if (node->low == -1 && PyErr_Occurred()) {
        return -1;
    }
    node->high_none = high == Py_None;
    node->high = node->high_none ? 0 : PyLong_AsLongLong(high);
    if (node->high == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (node->low < 0 || (!node->high_none && node->high < node->low)) {
        PyErr_SetString(PyExc_ValueError, "an interval is 0 <= low <= high");
        return -1;
    }
    return 0;
}

/* temporal_kernel(program) -> TemporalKernel (see above); OverflowError for bounds beyond 64 bits. */
static PyObject *
temporal_kernel(PyObject *self, PyObject *args)
{
    PyObject *program;
    if (!PyArg_ParseTuple(args, "O!", &PyTuple_Type, &program)) {
        return NULL;
    }
    Py_ssize_t n = PyTuple_GET_SIZE(program);
    if (n == 0) {
        PyErr_SetString(PyExc_ValueError, "a formula has at least one node");
        return NULL;
    }
    TemporalKernel *kernel = PyObject_New(TemporalKernel, &TemporalKernelType);
    if (kernel == NULL) {
        return NULL;
    }
    kernel->n = 0;
    kernel->nodes = PyMem_Calloc(n, sizeof(TNode));
    kernel->read = PyMem_Calloc(n, 1);
    if (kernel->nodes == NULL || kernel->read == NULL) {
        Py_DECREF(kernel);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        kernel->n = k + 1;  /* the nodes parsed so far are freed on failure */
        if (parse_node(PyTuple_GET_ITEM(program, k), &kernel->nodes[k], k) < 0) {
            Py_DECREF(kernel);
            return NULL;
        }
    }
    return (PyObject *)kernel;
}
#endif

/* plain_structure(line) -> True when a JSON line that msgspec decoded surely nests at most
 * JSON_MAX_DEPTH levels and gives no key twice in one object (json_structure.structure_problem
 * would find nothing); False leaves the line to that definition: a backslash anywhere (a key's
 * escapes must be decoded to compare it), more than JSON_MAX_KEYS keys open at once, or a line
 * that is not what it should be.
 *
 * With no backslash in the line every quote opens or closes a string, so the bytes inside strings
 * are the prefix parity of the quotes, sixteen bytes at a time (SSE2 where there is, a table
 * elsewhere). Outside strings only brackets, braces and colons matter: a colon follows its key (JSON
 * allows nothing but blanks between), which ends at the quote before it, and belongs to the
 * innermost open object. A key is compared with the earlier keys of its object only when one of them
 * has its length and last byte; equal keys are then equal bytes. */
#define JSON_MAX_DEPTH 64
#define JSON_MAX_KEYS 512

static const unsigned char json_byte_class[256] = {['"'] = 1, [':'] = 2, ['{'] = 2, ['}'] = 2, ['['] = 2, [']'] = 2};

/* For the len <= 16 bytes at s: bits of the quotes (*quotes) and of colons, brackets and braces. */
static inline unsigned
structural_bits(const char *s, Py_ssize_t len, unsigned *quotes)
{
#ifdef __SSE2__
    if (len == 16) {
        __m128i block = _mm_loadu_si128((const __m128i *)s);
        *quotes = (unsigned)_mm_movemask_epi8(_mm_cmpeq_epi8(block, _mm_set1_epi8('"')));
        __m128i hits = _mm_or_si128(
            _mm_cmpeq_epi8(block, _mm_set1_epi8(':')),
            _mm_or_si128(_mm_or_si128(_mm_cmpeq_epi8(block, _mm_set1_epi8('{')), _mm_cmpeq_epi8(block, _mm_set1_epi8('}'))),
                         _mm_or_si128(_mm_cmpeq_epi8(block, _mm_set1_epi8('[')), _mm_cmpeq_epi8(block, _mm_set1_epi8(']')))));
        return (unsigned)_mm_movemask_epi8(hits);
    }
#endif
    unsigned bits = 0, q = 0;
    for (Py_ssize_t k = 0; k < len; k++) {
        unsigned char c = json_byte_class[(unsigned char)s[k]];
        q |= (unsigned)(c == 1) << k;
        bits |= (unsigned)(c == 2) << k;
    }
    *quotes = q;
    return bits;
}

static PyObject *
plain_structure(PyObject *self, PyObject *arg)
{
    const char *s;
    Py_ssize_t n;
    if (PyBytes_Check(arg)) {
        s = PyBytes_AS_STRING(arg);
        n = PyBytes_GET_SIZE(arg);
    }
    else if (PyUnicode_Check(arg)) {
        s = PyUnicode_AsUTF8AndSize(arg, &n);
        if (s == NULL) {
            PyErr_Clear();  /* lone surrogates: the definition decides */
            Py_RETURN_FALSE;
        }
    }
    else {
        Py_RETURN_FALSE;
    }
    if (n == 0 || memchr(s, '\\', (size_t)n) != NULL) {
        Py_RETURN_FALSE;
    }
    char is_object[JSON_MAX_DEPTH + 1];
    int first_key[JSON_MAX_DEPTH + 1];  /* per open container: where its keys start in key_at */
    uint64_t seen[JSON_MAX_DEPTH + 1];  /* per open object: a bit per (length, last byte) of its keys */
    const char *key_at[JSON_MAX_KEYS];
    Py_ssize_t key_len[JSON_MAX_KEYS];
    int depth = 0, n_keys = 0;
    unsigned inside = 0;  /* all ones while a string is open at a block's start */
    is_object[0] = 0;
    first_key[0] = 0;
    seen[0] = 0;
    for (Py_ssize_t base = 0; base < n; base += 16) {
        unsigned quotes, bits = structural_bits(s + base, n - base < 16 ? n - base : 16, &quotes);
        unsigned in_string = quotes;  /* prefix parity: set from an opening quote to before its closing one */
        in_string ^= in_string << 1;
        in_string ^= in_string << 2;
        in_string ^= in_string << 4;
        in_string ^= in_string << 8;
        in_string = (in_string ^ inside) & 0xFFFFu;
        inside = (in_string >> 15) & 1u ? 0xFFFFu : 0u;  /* the parity after the block's last byte */
        bits &= ~in_string;
        while (bits != 0) {
            const char *p = s + base + __builtin_ctz(bits);
            bits &= bits - 1;
            switch (*p) {
            case ':': {
                Py_ssize_t close = (p - s) - 1, open;  /* indices: no pointer ever leaves the line */
                while (close >= 0 && s[close] != '"') {  /* blanks between a key and its colon */
                    close--;
                }
                for (open = close - 1; open >= 0 && s[open] != '"'; open--) {
                }
                if (open < 0 || !is_object[depth]) {
                    Py_RETURN_FALSE;
                }
                Py_ssize_t len = close - open - 1;
                uint64_t bit = (uint64_t)1 << ((len * 7 + (unsigned char)s[close - 1]) & 63);
                if (seen[depth] & bit) {
                    for (int k = first_key[depth]; k < n_keys; k++) {
                        if (key_len[k] == len && memcmp(key_at[k], s + open + 1, (size_t)len) == 0) {
                            Py_RETURN_FALSE;
                        }
                    }
                }
                if (n_keys == JSON_MAX_KEYS) {
                    Py_RETURN_FALSE;
                }
                seen[depth] |= bit;
                key_at[n_keys] = s + open + 1;
                key_len[n_keys] = len;
                n_keys++;
                break;
            }
            case '{':
            case '[':
                if (depth == JSON_MAX_DEPTH) {
                    Py_RETURN_FALSE;
                }
                depth++;
                is_object[depth] = *p == '{';
                first_key[depth] = n_keys;
                seen[depth] = 0;
                break;
            default:  /* a closing bracket or brace */
                if (depth == 0) {
                    Py_RETURN_FALSE;
                }
                n_keys = first_key[depth];
                depth--;
                break;
            }
        }
    }
    if (depth != 0 || inside) {
        Py_RETURN_FALSE;
    }
    Py_RETURN_TRUE;
}

static PyMethodDef methods[] = {
    {"comparison", comparison, METH_VARARGS, "One comparison on the compiled pair loop; its lean record when green (matching.compare)."},
    {"pairs", pairs, METH_VARARGS, "The compatible pairs of blocks with their differences, sorted (matching.loop_pairs)."},
    {"largest", largest, METH_O, "Per attribute, the largest difference and the first pair having it (matching._largest)."},
    {"pair_records", pair_records, METH_VARARGS, "The lean trace records of matched pairs (matching.decide)."},
    {"ids_of", ids_of, METH_O, "The ids of detections as traces show them (ObjectList.ids)."},
    {"conflicts", conflicts, METH_VARARGS, "The forced pairs and the score matrix of the others (matching._best_positions_lists)."},
    {"assignment", assignment, METH_VARARGS, "The positive cells of a maximum-score assignment, as scipy chooses it (matching._assign)."},
    {"place_boxes", place_boxes, METH_VARARGS, "Image detections placed in the vehicle frame (camera.CameraModel.place_all)."},
    {"shift", shift, METH_VARARGS, "The vehicle's motion over a gap from its ego states (alignment.EgoHistory.shift)."},
    {"align", align, METH_VARARGS, "The shift over a gap and the rows moved by it (alignment.EgoHistory.moved)."},
    {"rows_of", rows_of, METH_VARARGS, "Object rows of detections, or None for a value that is not a float (ObjectList.from_event)."},
    {"motion_of", motion_of, METH_VARARGS, "Velocities and given distances of detections, or None when all are static (ObjectList.motion)."},
    {"codes_of", codes_of, METH_VARARGS, "Class codes of detections whose names the class table has seen (ClassTable.codes)."},
    {"kept_index", kept_index, METH_VARARGS, "Indices of the rows at or above a confidence floor (ObjectList.kept)."},
#ifdef __SIZEOF_INT128__
    {"temporal_kernel", temporal_kernel, METH_VARARGS, "A temporal formula's automata, stepped in C (rvmon.temporal.stepping.native_kernel)."},
#endif
    {"round6", round6, METH_O, "round(value, 6), Python's, without its digit conversion where no tie is near (trace numbers)."},
    {"zones", zones, METH_VARARGS, "Zones of object rows, -1 where zone_of must decide (RegionOfInterest.classify_rows)."},
    {"plain_structure", plain_structure, METH_O, "True when a decoded JSON line surely nests <= 64 deep with each key once (json_structure)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native", "The monitor's hot loops, compiled.", -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__native(void)
{
    PyObject **names[] = {&name_id,     &name_box, &name_depth, &name_class, &name_confidence, &name_left,
                          &name_top,    &name_width, &name_height, &name_x, &name_y, &name_distance, &name_vx, &name_vy};
    const char *texts[] = {"id", "box", "depth", "class_", "confidence", "left", "top", "width", "height", "x", "y", "distance", "vx", "vy"};
    for (size_t k = 0; k < sizeof(names) / sizeof(names[0]); k++) {
        if ((*names[k] = PyUnicode_InternFromString(texts[k])) == NULL) {
            return NULL;
        }
    }
    if ((empty_tuple = PyTuple_New(0)) == NULL) {
        return NULL;
    }
#ifdef __SIZEOF_INT128__
    if (PyType_Ready(&TemporalKernelType) < 0) {
        return NULL;
    }
#endif
    return PyModule_Create(&module);
}
