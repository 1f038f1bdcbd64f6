/* The CPython binding of rvmon's runtime (runtime/rvmon_rt.c): rvmon.kernel._kernel.
 *
 * Argument conversion and record building only; every computation is the runtime's, whose
 * functions restate the Python definitions (rvmon.kernel.reference names them) bit for bit. The
 * binding hands back to Python what the runtime leaves undecided:
 * - zones() returns -1 where the runtime cannot decide exactly (a curved path near an edge); the
 *   caller places the point with zone_of, the definition;
 * - rows_of() returns None for a value that is not a float (Python's int arithmetic decides),
 *   codes_of() None for a class name the class table has not met (it interns it), comparison() None
 *   for blocks beyond its candidate limit and the pairs alone for anything but a green lean
 *   comparison (decide() finishes those);
 * - round6 takes Python's own decimal conversion where the runtime says undecided.
 * Scratch memory for the runtime is allocated here, per call, at the size the runtime states.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#include <math.h>

#include <stdint.h>
#include <string.h>

#include "runtime/rvmon_rt.h"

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
            PyObject *distance = PyFloat_FromDouble(rvmon_range(x, y));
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
index_values(PyObject *list, rvmon_index *out, Py_ssize_t bound)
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

/* A list of rows as runtime rows (distance, x, y, width, height; confidence 0: unread). */
static rvmon_row *
rows_matrix(PyObject *rows, Py_ssize_t *n)
{
    *n = PyList_GET_SIZE(rows);
    rvmon_row *matrix = PyMem_Malloc(sizeof(rvmon_row) * (size_t)(*n > 0 ? *n : 1));
    if (matrix == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t k = 0; k < *n; k++) {
        double v[5];
        if (row_values(PyList_GET_ITEM(rows, k), v, 5) < 0) {
            PyMem_Free(matrix);
            return NULL;
        }
        matrix[k] = (rvmon_row){v[0], v[1], v[2], v[3], v[4], 0.0};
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

/* Scratch memory for the runtime: an arena over a buffer of the stated size (NULL with MemoryError). */
static void *
scratch_arena(rvmon_arena *arena, size_t size)
{
    void *memory = PyMem_Malloc(size ? size : 1);
    if (memory == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    rvmon_arena_init(arena, memory, size);
    return memory;
}

/* A runtime status as a Python exception (NULL): what it refused, in the binding's words. */
static PyObject *
refused(int status, const char *what)
{
    if (status == RVMON_FULL) {
        PyErr_Format(PyExc_MemoryError, "%s: the runtime's scratch memory is too small (a binding defect)", what);
    }
    else if (status == RVMON_RANGE) {
        PyErr_Format(PyExc_OverflowError, "%s: a stamp or bound beyond 2^61 ns", what);
    }
    else {
        PyErr_Format(PyExc_ValueError, "%s", what);
    }
    return NULL;
}

static PyObject *index_list(const rvmon_index *values, Py_ssize_t n); /* the indices as a list of ints */

/* The pairs of one block given as two lists of object indices, appended to out. */
static int
block(const rvmon_row *a, const long *ca, Py_ssize_t na, const rvmon_row *b, const long *cb, Py_ssize_t nb, PyObject *mine,
      PyObject *theirs, const double *limit, int same_class, rvmon_pair *out, rvmon_index capacity, rvmon_index *count)
{
    Py_ssize_t n_mine = PyList_GET_SIZE(mine), n_theirs = PyList_GET_SIZE(theirs);
    rvmon_index *im = PyMem_Malloc(sizeof(rvmon_index) * (size_t)(n_mine + n_theirs + 1));
    if (im == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    rvmon_index *it = im + n_mine;
    int status = -1;
    if (index_values(mine, im, na) == 0 && index_values(theirs, it, nb) == 0) {
        status = rvmon_block_pairs(a, ca, b, cb, im, n_mine, it, n_theirs, limit, same_class, out, capacity, count);
        if (status != RVMON_OK) {
            refused(status, "pairs");
            status = -1;
        }
    }
    PyMem_Free(im);
    return status;
}

/* Sorts pairs (rvmon_sort_pairs): 1 disjoint, 0 not, -1 with an exception set. */
static int
sort_pairs(rvmon_pair *pairs, rvmon_index n, Py_ssize_t na, Py_ssize_t nb)
{
    rvmon_arena arena;
    void *memory = scratch_arena(&arena, rvmon_sort_pairs_scratch(na, nb));
    if (memory == NULL) {
        return -1;
    }
    int disjoint = rvmon_sort_pairs(pairs, n, na, nb, &arena);
    PyMem_Free(memory);
    if (disjoint < 0) {
        refused(disjoint, "pairs out of range");
        return -1;
    }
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
pair_lists(const rvmon_pair *found, rvmon_index n, PyObject **rows, PyObject **cols, PyObject **diffs)
{
    *rows = PyList_New(n);
    *cols = PyList_New(n);
    *diffs = PyList_New(n);
    if (*rows == NULL || *cols == NULL || *diffs == NULL) {
        goto fail;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        const rvmon_pair *pair = found + k;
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
 * matching.loop_pairs: every (i, j) of each block (mine, theirs) whose differences satisfy the
 * limits (already widened by the tolerance) and, with same_class, whose class codes agree, in
 * increasing (row, col) order; diffs holds (distance, position, width, height) tuples. disjoint: no
 * row and no column occurs twice (the matching is forced).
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
    rvmon_row *a = NULL, *b = NULL;
    long *ca = NULL, *cb = NULL;
    rvmon_pair *found = NULL;
    rvmon_index n_found = 0;
    PyObject *out_rows = NULL, *out_cols = NULL, *out_diffs = NULL, *result = NULL;

    if ((a = rows_matrix(rows_a, &na)) == NULL || (b = rows_matrix(rows_b, &nb)) == NULL) {
        goto done;
    }
    if (same_class && ((ca = codes_array(codes_a, na)) == NULL || (cb = codes_array(codes_b, nb)) == NULL)) {
        goto done;
    }
    double capacity = 0.0; /* every candidate of every block */
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(blocks); k++) {
        PyObject *pair = PyTuple_GET_ITEM(blocks, k);
        if (!PyTuple_Check(pair) || PyTuple_GET_SIZE(pair) != 2 || !PyList_Check(PyTuple_GET_ITEM(pair, 0)) ||
            !PyList_Check(PyTuple_GET_ITEM(pair, 1))) {
            PyErr_SetString(PyExc_TypeError, "a block is a (mine, theirs) tuple of two lists of object indices");
            goto done;
        }
        capacity += (double)PyList_GET_SIZE(PyTuple_GET_ITEM(pair, 0)) * (double)PyList_GET_SIZE(PyTuple_GET_ITEM(pair, 1));
    }
    if (capacity > (double)MAX_INDEX) {
        PyErr_SetString(PyExc_ValueError, "more candidate pairs than the kernel takes");
        goto done;
    }
    if ((found = PyMem_Malloc(sizeof(rvmon_pair) * ((size_t)capacity + 1))) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(blocks); k++) {
        PyObject *pair = PyTuple_GET_ITEM(blocks, k);
        if (block(a, ca, na, b, cb, nb, PyTuple_GET_ITEM(pair, 0), PyTuple_GET_ITEM(pair, 1), limit, same_class, found,
                  (rvmon_index)capacity, &n_found) < 0) {
            goto done;
        }
    }
    int disjoint = sort_pairs(found, n_found, na, nb);
    if (disjoint < 0 || pair_lists(found, n_found, &out_rows, &out_cols, &out_diffs) < 0) {
        goto done;
    }
    result = Py_BuildValue("(OOOO)", out_rows, out_cols, out_diffs, disjoint ? Py_True : Py_False);
done:
    PyMem_Free(a);
    PyMem_Free(b);
    PyMem_Free(ca);
    PyMem_Free(cb);
    PyMem_Free(found);
    Py_XDECREF(out_rows);
    Py_XDECREF(out_cols);
    Py_XDECREF(out_diffs);
    return result;
}

/* zones(rows, parameters) -> list of zone codes (0 outside, 1 clear, 2 focus, -1 undecided)
 *
 * RegionOfInterest.classify_rows on rvmon_zone. parameters: (x0, reach_squared, reverse, clear_end,
 * focus_start, focus_end, clear_hw, focus_hw, curve) with curve None (straight) or (cx, cy, vx, vy,
 * radius, left, wrap, special): RegionOfInterest's precomputed tests.
 */
static PyObject *
zones(PyObject *self, PyObject *args)
{
    PyObject *rows, *curve;
    rvmon_roi roi = {0};
    if (!PyArg_ParseTuple(args, "O!(ddpdddddO)", &PyList_Type, &rows, &roi.x0, &roi.reach_squared, &roi.reverse,
                          &roi.clear_end, &roi.focus_start, &roi.focus_end, &roi.clear_half_width, &roi.focus_half_width,
                          &curve)) {
        return NULL;
    }
    roi.curved = curve != Py_None;
    if (roi.curved && !PyArg_ParseTuple(curve, "dddddpdp", &roi.cx, &roi.cy, &roi.vx, &roi.vy, &roi.radius, &roi.left,
                                        &roi.wrap, &roi.special)) {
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
        PyObject *item = PyLong_FromLong(rvmon_zone(&roi, v[1], v[2]));
        if (item == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, k, item);
    }
    return out;
}

/* A list of (distance, position, width, height) tuples as runtime pairs (row k, col 0). */
static rvmon_pair *
diff_pairs(PyObject *diffs, Py_ssize_t n)
{
    rvmon_pair *out = PyMem_Malloc(sizeof(rvmon_pair) * (size_t)(n + 1));
    if (out == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        out[k].row = k;
        out[k].col = 0;
        if (row_values(PyList_GET_ITEM(diffs, k), out[k].diff, 4) < 0) {
            PyMem_Free(out);
            return NULL;
        }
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
    rvmon_pair *pairs = diff_pairs(diffs, PyList_GET_SIZE(diffs));
    if (pairs == NULL) {
        return NULL;
    }
    double top[4];
    rvmon_index at[4];
    rvmon_largest(pairs, PyList_GET_SIZE(diffs), top, at);
    PyMem_Free(pairs);
    return Py_BuildValue("((dn)(dn)(dn)(dn))", top[0], (Py_ssize_t)at[0], top[1], (Py_ssize_t)at[1], top[2],
                         (Py_ssize_t)at[2], top[3], (Py_ssize_t)at[3]);
}

/* round(value, 6), Python's: rvmon_round6, else Python's own digit conversion where it is undecided.
 * -1 with a Python exception set when that conversion fails (no memory). */
static int
round6_double(double value, double *out)
{
    if (rvmon_round6(value, out) == RVMON_OK) {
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

/* The motion entry of a row: (vx or None, vy or None, given_distance); 0, or -1 with an exception set. */
static int
motion_entry(PyObject *entry, rvmon_motion *out)
{
    if (!PyTuple_Check(entry) || PyTuple_GET_SIZE(entry) != 3) {
        PyErr_SetString(PyExc_TypeError, "a motion entry is (vx, vy, given_distance)");
        return -1;
    }
    PyObject *vx = PyTuple_GET_ITEM(entry, 0), *vy = PyTuple_GET_ITEM(entry, 1);
    *out = (rvmon_motion){0};
    if ((out->given_distance = PyObject_IsTrue(PyTuple_GET_ITEM(entry, 2))) < 0) {
        return -1;
    }
    if ((out->has_vx = vx != Py_None) && (out->vx = PyFloat_AsDouble(vx)) == -1.0 && PyErr_Occurred()) {
        return -1;
    }
    if ((out->has_vy = vy != Py_None) && (out->vy = PyFloat_AsDouble(vy)) == -1.0 && PyErr_Occurred()) {
        return -1;
    }
    return 0;
}

/* The rows at the evaluation time, each moved by rvmon_move_row with (gap, dx, dy, cos, sin)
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
        rvmon_motion own;
        if (row_values(row, v, 6) < 0 || (motion != Py_None && motion_entry(PyList_GET_ITEM(motion, k), &own) < 0)) {
            goto fail;
        }
        rvmon_row in = {v[0], v[1], v[2], v[3], v[4], v[5]};
        rvmon_row at = rvmon_move_row(in, motion != Py_None ? &own : NULL, gap, dx, dy, c, s);
        PyObject *moved = PyTuple_New(6);
        if (moved == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, k, moved); /* owned by out from here on, also on failure */
        double values[3] = {at.distance, at.x, at.y};
        for (int m = 0; m < 3; m++) {
            PyObject *item = PyFloat_FromDouble(values[m]);
            if (item == NULL) {
                goto fail;
            }
            PyTuple_SET_ITEM(moved, m, item);
        }
        for (int m = 3; m < 6; m++) { /* width, height and confidence stay: the very objects */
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

/* conflicts(rows, cols, diffs, inside_a, inside_b, scale, score) -> (forced, n_rows, n_cols, scores, positions)
 *
 * rvmon_conflicts of these pairs, for matching._best_positions_lists: the forced positions as a
 * list, the score matrix and the cell positions as bytes (float64, int64).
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
    rvmon_index *r = PyMem_Malloc(sizeof(rvmon_index) * 2 * (size_t)(n + 1)), *c = r ? r + n + 1 : NULL;
    rvmon_pair *pairs = NULL;
    unsigned char *in_a = NULL;
    void *memory = NULL;
    PyObject *forced = NULL, *result = NULL, *scores = NULL, *positions = NULL;
    if (r == NULL || (pairs = diff_pairs(diffs, n)) == NULL) {
        if (r == NULL) {
            PyErr_NoMemory();
        }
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
    }
    if ((double)(n_rows_all < n ? n_rows_all : n) * (double)(n_cols_all < n ? n_cols_all : n) > (double)MAX_INDEX) {
        PyErr_SetString(PyExc_ValueError, "a score matrix larger than the kernel takes");  /* its rows and columns each hold a pair */
        goto done;
    }
    if ((in_a = PyMem_Calloc((size_t)(n_rows_all + n_cols_all + 1), 1)) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    unsigned char *in_b = in_a + n_rows_all;
    rvmon_arena arena;
    rvmon_split split;
    if (index_mask(inside_a, in_a, n_rows_all) < 0 || index_mask(inside_b, in_b, n_cols_all) < 0 ||
        (memory = scratch_arena(&arena, rvmon_conflicts_scratch(n, n_rows_all, n_cols_all))) == NULL) {
        goto done;
    }
    int status = rvmon_conflicts(pairs, n, n_rows_all, n_cols_all, in_a, in_b, scale, score, &split, &arena);
    if (status != RVMON_OK) {
        refused(status, "conflicts");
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
    result = Py_BuildValue("(OnnOO)", forced, (Py_ssize_t)split.n_rows, (Py_ssize_t)split.n_cols, scores, positions);
done:
    PyMem_Free(r);
    PyMem_Free(pairs);
    PyMem_Free(in_a);
    PyMem_Free(memory);
    Py_XDECREF(forced);
    Py_XDECREF(scores);
    Py_XDECREF(positions);
    return result;
}

/* assignment(scores, n_rows, n_cols) -> the cells (row * n_cols + col) of the maximum-score
 * assignment whose score is positive, in row order (matching._assign, on rvmon_assign). */
static PyObject *
assignment(PyObject *self, PyObject *args)
{
    Py_buffer scores;
    Py_ssize_t n_rows, n_cols;
    if (!PyArg_ParseTuple(args, "y*nn", &scores, &n_rows, &n_cols)) {
        return NULL;
    }
    PyObject *result = NULL;
    rvmon_index *cells = NULL;
    void *memory = NULL;
    if (n_rows < 0 || n_cols < 0 || n_rows > MAX_INDEX || n_cols > MAX_INDEX ||
        (n_rows && n_cols > PY_SSIZE_T_MAX / (Py_ssize_t)sizeof(double) / n_rows) ||
        scores.len != (Py_ssize_t)sizeof(double) * n_rows * n_cols) {
        PyErr_SetString(PyExc_ValueError, "scores must hold n_rows x n_cols doubles");
        goto done;
    }
    cells = PyMem_Malloc(sizeof(rvmon_index) * (size_t)((n_rows < n_cols ? n_rows : n_cols) + 1));
    rvmon_arena arena;
    if (cells == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    if ((memory = scratch_arena(&arena, rvmon_assign_scratch(n_rows, n_cols))) == NULL) {
        goto done;
    }
    rvmon_index count;
    int status = rvmon_assign((const double *)scores.buf, n_rows, n_cols, cells, &count, &arena);
    if (status == RVMON_INVALID) {
        PyErr_SetString(PyExc_ValueError, "the score matrix holds NaN or infinite entries, or has no finite assignment");
    }
    else if (status != RVMON_OK) {
        refused(status, "assignment");
    }
    else {
        result = index_list(cells, count);
    }
done:
    PyMem_Free(cells);
    PyMem_Free(memory);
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
 * camera.CameraModel.place_all on rvmon_place_box: camera is (right, bottom, tolerance, fx, fy, cx,
 * cy, x, y, r00, r01, r02, r10, r11, r12); a row is (range, x, y, width, height, confidence).
 */
static PyObject *
place_boxes(PyObject *self, PyObject *args)
{
    PyObject *detections;
    rvmon_camera k;
    if (!PyArg_ParseTuple(args, "O!(ddddddddddddddd)", &PyList_Type, &detections, &k.right, &k.bottom, &k.tolerance, &k.fx,
                          &k.fy, &k.cx, &k.cy, &k.x, &k.y, &k.r00, &k.r01, &k.r02, &k.r10, &k.r11, &k.r12)) {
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
    for (Py_ssize_t j = 0; j < n; j++) {
        PyObject *detection = PyList_GET_ITEM(detections, j);
        if (j == 0) {
            for (int m = 0; m < 3; m++) {
                if (field_of((PyObject *)Py_TYPE(detection), detection_names[m], &of_detection[m]) < 0) {
                    goto fail;
                }
            }
        }
        if ((box = field_value(detection, &of_detection[0])) == NULL) {
            goto fail;
        }
        if (j == 0) {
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
        rvmon_row placed;
        if (rvmon_place_box(&k, left, top, width, height, d, &placed) != RVMON_OK) {
            Py_DECREF(out);
            return Py_BuildValue("([]n)", j);
        }
        double values[5] = {placed.distance, placed.x, placed.y, placed.width, placed.height};
        PyObject *row = PyTuple_New(6);
        if (row == NULL) {
            goto fail;
        }
        PyList_SET_ITEM(out, j, row); /* owned by out from here on, also on failure */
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

/* Ego state k of [(t_ns, speed, yaw rate), ...] as a runtime state. */
static int
state_at(PyObject *states, Py_ssize_t k, rvmon_ego *out)
{
    PyObject *state = PyList_GET_ITEM(states, k);
    if (!PyTuple_Check(state) || PyTuple_GET_SIZE(state) != 3) {
        PyErr_SetString(PyExc_TypeError, "an ego state is (t_ns, speed, yaw rate)");
        return -1;
    }
    out->t = as_ns(PyTuple_GET_ITEM(state, 0));
    out->speed = PyFloat_AsDouble(PyTuple_GET_ITEM(state, 1));
    out->yaw_rate = PyFloat_AsDouble(PyTuple_GET_ITEM(state, 2));
    return PyErr_Occurred() ? -1 : 0;
}

/* The vehicle's motion from t0 to t1 (rvmon_ego_motion) over the states in force over the gap only:
 * from the one in force at t0 (else the first) to the first at or after t1, read from the newest. */
static int
ego_motion(PyObject *states, long long t0, long long t1, double straight_turn, double motion[3])
{
    Py_ssize_t n = PyList_GET_SIZE(states);
    if (n == 0 || t1 <= t0) {
        PyErr_SetString(PyExc_ValueError, "the motion over a gap needs an ego state and t0_ns < t1_ns");
        return -1;
    }
    Py_ssize_t first = n - 1;
    rvmon_ego state;
    if (state_at(states, first, &state) < 0) {
        return -1;
    }
    while (first > 0 && state.t > t0) {
        if (state_at(states, --first, &state) < 0) {
            return -1;
        }
    }
    Py_ssize_t end = first + 1; /* one past the last state read: the first stamped at or after t1 */
    while (end < n) {
        if (state_at(states, end, &state) < 0) {
            return -1;
        }
        end++;
        if (state.t >= t1) {
            break;
        }
    }
    rvmon_ego *slice = PyMem_Malloc(sizeof(rvmon_ego) * (size_t)(end - first));
    if (slice == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    int status = 0;
    for (Py_ssize_t k = first; k < end && status == 0; k++) {
        status = state_at(states, k, &slice[k - first]);
    }
    if (status == 0 && rvmon_ego_motion(slice, end - first, t0, t1, straight_turn, motion) != RVMON_OK) {
        PyErr_SetString(PyExc_ValueError, "the motion over a gap needs an ego state and t0_ns < t1_ns");
        status = -1;
    }
    PyMem_Free(slice);
    return status;
}

/* shift(states, t0_ns, t1_ns, straight_turn) -> (dx, dy, dyaw): alignment.EgoHistory.shift over its states
 * [(t_ns, speed, yaw rate), ...] in time order (at least one), for t0_ns < t1_ns. */
static PyObject *
shift(PyObject *self, PyObject *args)
{
    PyObject *states;
    long long t0, t1;
    double straight_turn, motion[3];
    if (!PyArg_ParseTuple(args, "O!LLd", &PyList_Type, &states, &t0, &t1, &straight_turn)) {
        return NULL;
    }
    if (ego_motion(states, t0, t1, straight_turn, motion) < 0) {
        return NULL;
    }
    return Py_BuildValue("(ddd)", motion[0], motion[1], motion[2]);
}

/* align(states, t0_ns, t1_ns, straight_turn, rows, motion) -> (dx, dy, dyaw, moved rows):
 * alignment.EgoHistory.moved, the shift and then the rows moved with its Mover's parameters. */
static PyObject *
align(PyObject *self, PyObject *args)
{
    PyObject *states, *rows, *motion;
    long long t0, t1;
    double straight_turn, m[3];
    if (!PyArg_ParseTuple(args, "O!LLdO!O", &PyList_Type, &states, &t0, &t1, &straight_turn, &PyList_Type, &rows, &motion)) {
        return NULL;
    }
    if (ego_motion(states, t0, t1, straight_turn, m) < 0) {
        return NULL;
    }
    PyObject *moved = moved_rows(rows, motion, (double)(t1 - t0) / 1e9, m[0], m[1], cos(m[2]), sin(m[2]));
    if (moved == NULL) {
        return NULL;
    }
    return Py_BuildValue("(dddN)", m[0], m[1], m[2], moved);
}

/* The inside objects (nonzero zone) and the kept objects outside of a list's kept objects. */
static int
split_kept(PyObject *kept, PyObject *zones, Py_ssize_t n, rvmon_index *all, rvmon_index *inside, rvmon_index *n_inside,
           rvmon_index *outside, rvmon_index *n_outside)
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
index_list(const rvmon_index *values, Py_ssize_t n)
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
green_record(const rvmon_pair *found, rvmon_index n_found, PyObject *green, PyObject *zones_a, PyObject *zones_b,
             Py_ssize_t n_inside_a, Py_ssize_t n_inside_b)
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
    PyObject *records = PyTuple_New(n_found), *tops = PyTuple_New(n_found ? 4 : 0), *inside = NULL, *result = NULL;
    if (records == NULL || tops == NULL) {
        goto done;
    }
    for (Py_ssize_t k = 0; k < n_found; k++) {
        const rvmon_pair *pair = found + k;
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
    if (n_found) {
        double top[4];
        rvmon_index at[4];
        rvmon_largest(found, n_found, top, at);
        for (int m = 0; m < 4; m++) {
            const rvmon_pair *pair = found + at[m];
            double rounded;
            if (round6_double(top[m], &rounded) < 0) {
                goto done;
            }
            PyObject *value = PyFloat_FromDouble(rounded);
            PyObject *ids = PyTuple_Pack(2, PyTuple_GET_ITEM(ids_a, pair->row), PyTuple_GET_ITEM(ids_b, pair->col));
            PyObject *record = (value && ids) ? PyObject_CallFunctionObjArgs(largest_type, PyTuple_GET_ITEM(attributes, m), value,
                                                                             PyTuple_GET_ITEM(limits, m), PyTuple_GET_ITEM(lines, m),
                                                                             ids, NULL)
                                              : NULL;
            Py_XDECREF(value);
            Py_XDECREF(ids);
            if (record == NULL) {
                goto done;
            }
            PyTuple_SET_ITEM(tops, m, record);
        }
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
 * their positions in found as a new list (rvmon_best_matching). 0, -1 with an exception set. */
static int
best_matching(const rvmon_pair *found, rvmon_index n, Py_ssize_t na, Py_ssize_t nb, const rvmon_index *in_a,
              rvmon_index n_in_a, const rvmon_index *in_b, rvmon_index n_in_b, const double *scale, double score,
              rvmon_pair *chosen, rvmon_index *n_chosen, PyObject **positions)
{
    unsigned char *inside = PyMem_Calloc((size_t)(na + nb + 1), 1);
    rvmon_index *picked = PyMem_Malloc(sizeof(rvmon_index) * (size_t)((na < nb ? na : nb) + 1));
    void *memory = NULL;
    rvmon_arena arena;
    int status = -1;
    if (inside == NULL || picked == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    if ((memory = scratch_arena(&arena, rvmon_best_matching_scratch(n, na, nb))) == NULL) {
        goto done;
    }
    for (rvmon_index k = 0; k < n_in_a; k++) {
        inside[in_a[k]] = 1;
    }
    for (rvmon_index k = 0; k < n_in_b; k++) {
        inside[na + in_b[k]] = 1;
    }
    rvmon_index count;
    int found_status = rvmon_best_matching(found, n, na, nb, inside, inside + na, scale, score, picked, &count, &arena);
    if (found_status == RVMON_INVALID) {
        PyErr_SetString(PyExc_ValueError, "the score matrix holds NaN or infinite entries, or has no finite assignment");
        goto done;
    }
    if (found_status != RVMON_OK) {
        refused(found_status, "matching");
        goto done;
    }
    for (rvmon_index k = 0; k < count; k++) {
        chosen[k] = found[picked[k]];
    }
    *n_chosen = count;
    if ((*positions = index_list(picked, count)) == NULL) {
        goto done;
    }
    status = 0;
done:
    PyMem_Free(inside);
    PyMem_Free(picked);
    PyMem_Free(memory);
    return status;
}

/* comparison(rows_a, codes_a, zones_a, kept_a, rows_b, codes_b, zones_b, kept_b, limits, same_class, max_candidates, green)
 *
 * matching.compare on the runtime's pair loop. The inside objects are the kept ones with a nonzero
 * zone; the blocks inside-A x kept-B and, when B has inside objects, kept-A outside x inside-B.
 * Returns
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
    rvmon_row *a = NULL, *b = NULL;
    long *ca = NULL, *cb = NULL;
    rvmon_index *index = NULL;
    rvmon_pair *found = NULL, *chosen = NULL;
    rvmon_index n_found = 0, n_chosen = 0;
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
    index = PyMem_Malloc(sizeof(rvmon_index) * (size_t)(3 * nka + 3 * nkb + 1));
    if (index == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    rvmon_index *all_a = index, *in_a = all_a + nka, *out_a = in_a + nka, *all_b = out_a + nka, *in_b = all_b + nkb;
    rvmon_index *out_b = in_b + nkb;
    rvmon_index n_in_a, n_out_a, n_in_b, n_out_b;
    if (split_kept(kept_a, zones_a, na, all_a, in_a, &n_in_a, out_a, &n_out_a) < 0 ||
        split_kept(kept_b, zones_b, nb, all_b, in_b, &n_in_b, out_b, &n_out_b) < 0) {
        goto done;
    }
    if (!n_in_b) {
        n_out_a = 0; /* the outside objects of A matter only as partners of inside objects of B */
    }
    double candidates = (double)n_in_a * nkb + (double)n_out_a * n_in_b;
    if (candidates > (double)max_candidates || candidates > (double)MAX_INDEX) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    rvmon_index capacity = (rvmon_index)candidates;
    if ((found = PyMem_Malloc(sizeof(rvmon_pair) * (size_t)(capacity + 1))) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    int status = rvmon_block_pairs(a, ca, b, cb, in_a, n_in_a, all_b, nkb, limit, same_class, found, capacity, &n_found);
    if (status == RVMON_OK) {
        status = rvmon_block_pairs(a, ca, b, cb, out_a, n_out_a, in_b, n_in_b, limit, same_class, found, capacity, &n_found);
    }
    if (status != RVMON_OK) {
        refused(status, "comparison");
        goto done;
    }
    int disjoint = sort_pairs(found, n_found, na, nb);
    if (disjoint < 0) {
        goto done;
    }
    if (green != Py_None) {
        /* the matching: the pairs themselves when forced, else a best one; it covers an object exactly
         * when the object is an end of one of its pairs */
        const rvmon_pair *matched = found;
        rvmon_index n_matched = n_found;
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
            if ((chosen = PyMem_Malloc(sizeof(rvmon_pair) * (size_t)((na < nb ? na : nb) + 1))) == NULL) {
                PyErr_NoMemory();
                goto done;
            }
            if (best_matching(found, n_found, na, nb, in_a, n_in_a, in_b, n_in_b, scale, score, chosen, &n_chosen, &positions) < 0) {
                goto done;
            }
            matched = chosen;
            n_matched = n_chosen;
        }
        Py_ssize_t covered_a = 0, covered_b = 0;
        for (Py_ssize_t k = 0; k < n_matched; k++) {
            covered_a += PyLong_AsLong(PyList_GET_ITEM(zones_a, matched[k].row)) != 0;
            covered_b += PyLong_AsLong(PyList_GET_ITEM(zones_b, matched[k].col)) != 0;
        }
        if (covered_a == n_in_a && covered_b == n_in_b) {
            result = green_record(matched, n_matched, green, zones_a, zones_b, n_in_a, n_in_b);
            goto done;
        }
    }
    if (pair_lists(found, n_found, &out_rows, &out_cols, &out_diffs) < 0 || (inside_a = index_list(in_a, n_in_a)) == NULL ||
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
    PyMem_Free(found);
    PyMem_Free(chosen);
    Py_XDECREF(positions);
    Py_XDECREF(out_rows);
    Py_XDECREF(out_cols);
    Py_XDECREF(out_diffs);
    Py_XDECREF(inside_a);
    Py_XDECREF(inside_b);
    return result;
}

/* ---------------------------------------------------------------------------------------------
 * The point-based temporal automata (rvmon.temporal.stepping) on the runtime's rvmon_tnode network.
 *
 * temporal_kernel(program) builds one network from the nodes that stepping.native_kernel lists,
 * children first: (kind, a, b, signal, comparison, constant, low, high). Its step(ns, values) is one
 * update_ns of the closures: every signal is read and tested here first, and a valuation the Python
 * check would refuse (a missing signal, a wrong type, NaN) returns None with no state changed, so
 * FormulaMonitor raises its own error; a time beyond the runtime's 2^61 ns raises OverflowError (the
 * caller then goes on with the closures). Each window node keeps one free slot for the next step
 * (grown here, the runtime never allocates). state() hands every automaton's state back in the
 * operators' Python form (explain, state_key).
 */
typedef struct {
    PyObject_HEAD
    Py_ssize_t n;
    rvmon_tnode *nodes;
    PyObject **signal, **constant; /* per node: the signal read and the constant compared with */
    double *constant_value;
    char *fast;                    /* a float signal compares with constant_value in the runtime */
    int *comparison;
    char *truth;                   /* the signals' truth values of the current instant */
} TemporalKernel;

static void
temporal_dealloc(TemporalKernel *self)
{
    for (Py_ssize_t k = 0; k < self->n; k++) {
        if (self->signal != NULL) {
            Py_XDECREF(self->signal[k]);
        }
        if (self->constant != NULL) {
            Py_XDECREF(self->constant[k]);
        }
        if (self->nodes != NULL) {
            PyMem_Free(self->nodes[k].windows.items);
        }
    }
    PyMem_Free(self->nodes);
    PyMem_Free(self->signal);
    PyMem_Free(self->constant);
    PyMem_Free(self->constant_value);
    PyMem_Free(self->fast);
    PyMem_Free(self->comparison);
    PyMem_Free(self->truth);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* The truth value of one signal, or -1 where the Python check refuses the value (no exception), or -2 on an error. */
static int
read_signal(const TemporalKernel *self, Py_ssize_t k, PyObject *values)
{
    PyObject *value, *name = self->signal[k];
    if (PyDict_CheckExact(values)) {
        value = PyDict_GetItemWithError(values, name);
        if (value == NULL) {
            return PyErr_Occurred() ? -2 : -1;
        }
        Py_INCREF(value);
    }
    else {
        value = PyObject_GetItem(values, name);
        if (value == NULL) {
            PyErr_Clear(); /* the Python check reads it again and raises what it raises */
            return -1;
        }
    }
    int result;
    if (self->nodes[k].kind == RVMON_T_ATOM) {
        result = value == Py_True ? 1 : value == Py_False ? 0 : -1;
    }
    else if (PyFloat_Check(value)) {
        double x = PyFloat_AS_DOUBLE(value);
        if (x != x) {
            result = -1;
        }
        else if (self->fast[k] && PyFloat_CheckExact(value)) {
            result = rvmon_compare(self->comparison[k], x, self->constant_value[k]);
        }
        else {
            result = PyObject_RichCompareBool(value, self->constant[k], self->comparison[k]);
            result = result < 0 ? -2 : result;
        }
    }
    else if (PyLong_Check(value) && !PyBool_Check(value)) { /* Python's exact int-float comparison */
        result = PyObject_RichCompareBool(value, self->constant[k], self->comparison[k]);
        result = result < 0 ? -2 : result;
    }
    else {
        result = -1;
    }
    Py_DECREF(value);
    return result;
}

/* One free window slot in every window node (doubling a full ring, oldest first); -1 with MemoryError. */
static int
make_room(TemporalKernel *self)
{
    for (Py_ssize_t k = 0; k < self->n; k++) {
        rvmon_windows *w = &self->nodes[k].windows;
        if (w->items == NULL || w->count < w->capacity) {
            continue; /* not a window node, or room */
        }
        rvmon_index capacity = 2 * w->capacity;
        rvmon_window *items = PyMem_Malloc(sizeof(rvmon_window) * (size_t)capacity);
        if (items == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        for (rvmon_index m = 0; m < w->count; m++) {
            items[m] = *rvmon_window_at(w, m);
        }
        PyMem_Free(w->items);
        w->items = items;
        w->capacity = capacity;
        w->head = 0;
    }
    return 0;
}

static PyObject *
temporal_step(TemporalKernel *self, PyObject *args)
{
    long long t;
    PyObject *values;
    if (!PyArg_ParseTuple(args, "LO", &t, &values)) {
        return NULL;
    }
    if (t > RVMON_NS_LIMIT || t < -RVMON_NS_LIMIT) {
        return refused(RVMON_RANGE, "temporal step");
    }
    for (Py_ssize_t k = 0; k < self->n; k++) { /* every input first: a bad valuation changes nothing */
        int kind = self->nodes[k].kind;
        if (kind == RVMON_T_ATOM || kind == RVMON_T_COMPARE) {
            int truth = read_signal(self, k, values);
            if (truth == -2) {
                return NULL;
            }
            if (truth == -1) {
                Py_RETURN_NONE;
            }
            self->truth[k] = (char)truth;
        }
    }
    if (make_room(self) < 0) {
        return NULL;
    }
    char value;
    int status = rvmon_temporal_step(self->nodes, self->n, t, self->truth, &value);
    if (status != RVMON_OK) {
        return refused(status, "temporal step");
    }
    return PyBool_FromLong(value);
}

static PyObject *
temporal_reset(TemporalKernel *self, PyObject *unused)
{
    rvmon_temporal_reset(self->nodes, self->n);
    Py_RETURN_NONE;
}

/* Per node (value, inner value, seen, previous, last instant or None, windows as [lo, hi or None, first, last]). */
static PyObject *
temporal_state(TemporalKernel *self, PyObject *unused)
{
    PyObject *out = PyList_New(self->n);
    for (Py_ssize_t k = 0; out != NULL && k < self->n; k++) {
        rvmon_tnode *node = &self->nodes[k];
        PyObject *windows = PyList_New(node->windows.count);
        for (Py_ssize_t m = 0; windows != NULL && m < node->windows.count; m++) {
            const rvmon_window *w = rvmon_window_at(&node->windows, m);
            PyObject *item = w->open ? Py_BuildValue("[LOLL]", (long long)w->lo, Py_None, (long long)w->first, (long long)w->last)
                                     : Py_BuildValue("[LLLL]", (long long)w->lo, (long long)w->hi, (long long)w->first,
                                                     (long long)w->last);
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
    .tp_name = "rvmon.kernel._kernel.TemporalKernel",
    .tp_basicsize = sizeof(TemporalKernel),
    .tp_dealloc = (destructor)temporal_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A temporal formula's automata, stepped by the runtime (temporal_kernel).",
    .tp_methods = temporal_methods,
};

static int
parse_node(TemporalKernel *self, PyObject *spec, Py_ssize_t k)
{
    rvmon_tnode *node = &self->nodes[k];
    PyObject *signal, *constant, *low, *high;
    int comparison;
    if (!PyTuple_Check(spec)) {
        PyErr_SetString(PyExc_TypeError, "a temporal node is a tuple");
        return -1;
    }
    Py_ssize_t a, b;
    if (!PyArg_ParseTuple(spec, "innOiOOO", &node->kind, &a, &b, &signal, &comparison, &constant, &low, &high)) {
        return -1;
    }
    node->a = a;
    node->b = b;
    if (comparison < Py_LT || comparison > Py_GE) {
        PyErr_SetString(PyExc_ValueError, "a temporal node has no known comparison");
        return -1;
    }
    self->comparison[k] = comparison; /* Python's Py_LT .. Py_GE are the runtime's RVMON_LT .. RVMON_GE */
    if (node->kind == RVMON_T_ATOM || node->kind == RVMON_T_COMPARE) {
        if (!PyUnicode_Check(signal)) {
            PyErr_SetString(PyExc_TypeError, "a signal name is a string");
            return -1;
        }
        self->signal[k] = Py_NewRef(signal);
    }
    self->constant[k] = Py_NewRef(constant);
    node->constant = constant == Py_True;
    if (node->kind == RVMON_T_COMPARE) {
        if (PyFloat_CheckExact(constant)) {
            self->constant_value[k] = PyFloat_AS_DOUBLE(constant);
            self->fast[k] = self->constant_value[k] == self->constant_value[k];
        }
        else if (PyLong_CheckExact(constant)) { /* an int constant compares exactly as a double up to 2^53 */
            int overflow;
            long long c = PyLong_AsLongLongAndOverflow(constant, &overflow);
            if (c == -1 && PyErr_Occurred()) {
                return -1;
            }
            self->fast[k] = !overflow && c >= -(1LL << 53) && c <= (1LL << 53);
            self->constant_value[k] = (double)c;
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
    int status = rvmon_temporal_check(node, k);
    if (status == RVMON_RANGE) {
        PyErr_SetString(PyExc_OverflowError, "an interval bound beyond 2^61 ns");
        return -1;
    }
    if (status != RVMON_OK) {
        PyErr_SetString(PyExc_ValueError, "a temporal node refers to a later node, lacks an input, has no known kind "
                                          "or an interval that is not 0 <= low <= high");
        return -1;
    }
    if (node->kind == RVMON_T_ONCE_WINDOW || node->kind == RVMON_T_HISTORICALLY_WINDOW || node->kind == RVMON_T_SINCE) {
        node->windows.capacity = 8;
        if ((node->windows.items = PyMem_Malloc(sizeof(rvmon_window) * 8)) == NULL) {
            PyErr_NoMemory();
            return -1;
        }
    }
    return 0;
}

/* temporal_kernel(program) -> TemporalKernel (see above); OverflowError for bounds beyond 2^61 ns. */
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
    kernel->n = n;
    kernel->nodes = PyMem_Calloc((size_t)n, sizeof(rvmon_tnode));
    kernel->signal = PyMem_Calloc((size_t)n, sizeof(PyObject *));
    kernel->constant = PyMem_Calloc((size_t)n, sizeof(PyObject *));
    kernel->constant_value = PyMem_Calloc((size_t)n, sizeof(double));
    kernel->fast = PyMem_Calloc((size_t)n, 1);
    kernel->comparison = PyMem_Calloc((size_t)n, sizeof(int));
    kernel->truth = PyMem_Calloc((size_t)n, 1);
    if (kernel->nodes == NULL || kernel->signal == NULL || kernel->constant == NULL || kernel->constant_value == NULL ||
        kernel->fast == NULL || kernel->comparison == NULL || kernel->truth == NULL) {
        Py_DECREF(kernel);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        if (parse_node(kernel, PyTuple_GET_ITEM(program, k), k) < 0) {
            Py_DECREF(kernel);
            return NULL;
        }
    }
    rvmon_temporal_reset(kernel->nodes, n);
    return (PyObject *)kernel;
}

/* plain_structure(line) -> rvmon_plain_json of a line's bytes (json_structure.structure_problem
 * would find nothing when it is True); False leaves the line to that definition. */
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
            PyErr_Clear(); /* lone surrogates: the definition decides */
            Py_RETURN_FALSE;
        }
    }
    else {
        Py_RETURN_FALSE;
    }
    return PyBool_FromLong(rvmon_plain_json(s, (size_t)n));
}

static PyMethodDef methods[] = {
    {"comparison", comparison, METH_VARARGS, "One comparison on the runtime's pair loop; its lean record when green (matching.compare)."},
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
    {"temporal_kernel", temporal_kernel, METH_VARARGS, "A temporal formula's automata, stepped by the runtime (stepping.native_kernel)."},
    {"round6", round6, METH_O, "round(value, 6), Python's, without its digit conversion where no tie is near (trace numbers)."},
    {"zones", zones, METH_VARARGS, "Zones of object rows, -1 where zone_of must decide (RegionOfInterest.classify_rows)."},
    {"plain_structure", plain_structure, METH_O, "True when a decoded JSON line surely nests <= 64 deep with each key once (json_structure)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernel", "rvmon's runtime (runtime/rvmon_rt.c), bound to CPython.", -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__kernel(void)
{
    PyObject **names[] = {&name_id,  &name_box,   &name_depth,  &name_class, &name_confidence, &name_left, &name_top,
                          &name_width, &name_height, &name_x,   &name_y,     &name_distance,   &name_vx,   &name_vy};
    const char *texts[] = {"id", "box", "depth", "class_", "confidence", "left", "top", "width", "height", "x", "y", "distance", "vx", "vy"};
    for (size_t k = 0; k < sizeof(names) / sizeof(names[0]); k++) {
        if ((*names[k] = PyUnicode_InternFromString(texts[k])) == NULL) {
            return NULL;
        }
    }
    if ((empty_tuple = PyTuple_New(0)) == NULL) {
        return NULL;
    }
    if (PyType_Ready(&TemporalKernelType) < 0) {
        return NULL;
    }
    return PyModule_Create(&module);
}
