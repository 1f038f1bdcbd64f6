/* rvmon_rt: the arithmetic of rvmon's per-list step, in pure C99 (see rvmon_rt.h). */
#include "rvmon_rt.h"

#include <math.h>
#include <string.h>

#if defined(__SSE2__) && defined(__GNUC__)
#include <emmintrin.h>
#define RVMON_SSE2 1
#endif

#define RVMON_PI 3.141592653589793 /* Python's math.pi */
/* A point's path coordinates within a relative CONFIRM of a decision are left to the definition. */
#define CONFIRM 1e-12
/* safe_zone.BOUNDARY_TOLERANCE: a point this far behind the path's start still counts. */
#define BOUNDARY_TOLERANCE 1e-9

/* ---- scratch memory ------------------------------------------------------------------------- */

void
rvmon_arena_init(rvmon_arena *arena, void *memory, size_t size)
{
    arena->base = memory;
    arena->size = memory != NULL ? size : 0;
    arena->used = 0;
}

/* The strictest alignment a scalar of this runtime needs. */
typedef union {
    double d;
    int64_t i;
    void *p;
    rvmon_index n;
} rvmon_max_align;

void *
rvmon_arena_take(rvmon_arena *arena, size_t count, size_t size)
{
    size_t align = sizeof(rvmon_max_align);
    size_t start = (arena->used + align - 1) / align * align;
    size_t bytes = (count ? count : 1) * size;
    if (size != 0 && count > ((size_t)-1) / size / 2) {
        return NULL;
    }
    if (start < arena->used || start > arena->size || bytes > arena->size - start) {
        return NULL;
    }
    arena->used = start + bytes;
    return arena->base + start;
}

/* What an arena must hold for count items of size bytes (alignment included). */
static size_t
room(size_t count, size_t size)
{
    return (count ? count : 1) * size + sizeof(rvmon_max_align);
}

/* ---- objects -------------------------------------------------------------------------------- */

double
rvmon_range(double x, double y)
{
    return sqrt(x * x + y * y);
}

rvmon_index
rvmon_kept(const rvmon_row *rows, rvmon_index n, double floor, rvmon_index *out)
{
    rvmon_index count = 0;
    for (rvmon_index k = 0; k < n; k++) {
        if (rows[k].confidence >= floor) {
            out[count++] = k;
        }
    }
    return count;
}

/* ---- rounding ------------------------------------------------------------------------------- */

/* Where |value * 1e6| < 2^40 the product is within 2^-14 of the exact one, so an integer nearest
 * the product that lies more than 1e-3 from a half is the exact one's, N; and N / 1e6, one correctly
 * rounded division of exact operands, is the double nearest N * 10^-6, which is what Python's
 * correctly rounded decimal conversion of those digits gives. */
int
rvmon_round6(double value, double *out)
{
    double scaled = value * 1e6;
    if (fabs(scaled) < 1099511627776.0 && fabs(fabs(scaled - trunc(scaled)) - 0.5) > 1e-3) {
        *out = rint(scaled) / 1e6;
        return RVMON_OK;
    }
    if (!isfinite(value)) {
        *out = value;
        return RVMON_OK;
    }
    return RVMON_UNDECIDED;
}

/* ---- zones ---------------------------------------------------------------------------------- */

static int
near(double value, double limit, double eps)
{
    return fabs(value - limit) <= eps;
}

/* A straight path needs only subtractions and comparisons, so its zones are exact. On a curve, atan2
 * and hypot may differ from Python's in the last bits, so a point whose path coordinates lie within a
 * relative 1e-12 of any decision is undecided. */
int
rvmon_zone(const rvmon_roi *roi, double x, double y)
{
    double d = x - roi->x0;
    if (!(d * d + y * y <= roi->reach_squared)) {
        return RVMON_OUTSIDE;
    }
    double s, offset;
    if (!roi->curved) {
        s = roi->reverse ? roi->x0 - x : d;
        offset = fabs(y);
    }
    else if (roi->special) {
        return -1;
    }
    else {
        double ux = x - roi->cx, uy = y - roi->cy;
        double angle = atan2(roi->vx * uy - roi->vy * ux, roi->vx * ux + roi->vy * uy);
        if (!roi->left) {
            angle = -angle;
        }
        int doubt = near(angle, roi->wrap, CONFIRM * (1.0 + fabs(roi->wrap)));
        if (angle < roi->wrap) {
            angle += 2.0 * RVMON_PI;
        }
        double r = hypot(ux, uy);
        s = angle * roi->radius;
        offset = fabs(r - roi->radius);
        double eps = CONFIRM * (1.0 + fabs(x) + fabs(y) + fabs(roi->cx) + fabs(roi->cy) + roi->radius);
        doubt = doubt || !isfinite(s) || !isfinite(offset) || near(s, -BOUNDARY_TOLERANCE, eps) ||
                near(s, roi->clear_end, eps) || near(s, roi->focus_start, eps) || near(s, roi->focus_end, eps) ||
                near(offset, roi->clear_half_width, eps) || near(offset, roi->focus_half_width, eps);
        if (doubt) {
            return -1;
        }
    }
    if (s >= -BOUNDARY_TOLERANCE) {
        if (s <= roi->clear_end && offset <= roi->clear_half_width) {
            return RVMON_CLEAR;
        }
        if (roi->focus_start <= s && s <= roi->focus_end && offset <= roi->focus_half_width) {
            return RVMON_FOCUS;
        }
    }
    return RVMON_OUTSIDE;
}

/* ---- compatible pairs ----------------------------------------------------------------------- */

int
rvmon_block_pairs(const rvmon_row *a, const long *codes_a, const rvmon_row *b, const long *codes_b,
                  const rvmon_index *mine, rvmon_index n_mine, const rvmon_index *theirs, rvmon_index n_theirs,
                  const double limit[RVMON_ATTRIBUTES], int same_class, rvmon_pair *out, rvmon_index capacity,
                  rvmon_index *count)
{
    for (rvmon_index x = 0; x < n_mine; x++) {
        rvmon_index i = mine[x];
        const rvmon_row *p = a + i;
        for (rvmon_index y = 0; y < n_theirs; y++) {
            rvmon_index j = theirs[y];
            if (same_class && codes_a[i] != codes_b[j]) {
                continue;
            }
            const rvmon_row *q = b + j;
            double dx = p->x - q->x, dy = p->y - q->y;
            double position = sqrt(dx * dx + dy * dy);
            if (!(position <= limit[1])) {
                continue;
            }
            double distance = fabs(p->distance - q->distance), width = fabs(p->width - q->width);
            double height = fabs(p->height - q->height);
            if (distance <= limit[0] && width <= limit[2] && height <= limit[3]) {
                if (*count >= capacity) {
                    return RVMON_FULL;
                }
                rvmon_pair *pair = out + (*count)++;
                pair->row = i;
                pair->col = j;
                pair->diff[0] = distance;
                pair->diff[1] = position;
                pair->diff[2] = width;
                pair->diff[3] = height;
            }
        }
    }
    return RVMON_OK;
}

static int
pair_before(const rvmon_pair *p, const rvmon_pair *q)
{
    return p->row < q->row || (p->row == q->row && p->col < q->col);
}

/* Heapsort: in place, no recursion, O(n log n); (row, col) keys are distinct, so the order is the one order. */
static void
sift_down(rvmon_pair *pairs, rvmon_index root, rvmon_index end)
{
    for (;;) {
        rvmon_index child = 2 * root + 1;
        if (child >= end) {
            return;
        }
        if (child + 1 < end && pair_before(pairs + child, pairs + child + 1)) {
            child++;
        }
        if (!pair_before(pairs + root, pairs + child)) {
            return;
        }
        rvmon_pair swap = pairs[root];
        pairs[root] = pairs[child];
        pairs[child] = swap;
        root = child;
    }
}

size_t
rvmon_sort_pairs_scratch(rvmon_index na, rvmon_index nb)
{
    return room((size_t)(na + nb), 1);
}

int
rvmon_sort_pairs(rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb, rvmon_arena *scratch)
{
    int ordered = 1; /* one block of ascending rows and columns is in order already */
    for (rvmon_index k = 1; k < n && ordered; k++) {
        ordered = pair_before(pairs + k - 1, pairs + k);
    }
    if (!ordered) {
        for (rvmon_index root = n / 2; root-- > 0;) {
            sift_down(pairs, root, n);
        }
        for (rvmon_index end = n - 1; end > 0; end--) {
            rvmon_pair swap = pairs[0];
            pairs[0] = pairs[end];
            pairs[end] = swap;
            sift_down(pairs, 0, end);
        }
    }
    size_t mark = scratch->used;
    unsigned char *used = rvmon_arena_take(scratch, (size_t)(na + nb), 1);
    if (used == NULL) {
        return RVMON_FULL;
    }
    memset(used, 0, (size_t)(na + nb));
    int disjoint = 1, status = RVMON_OK;
    for (rvmon_index k = 0; k < n && disjoint; k++) {
        if (pairs[k].row < 0 || pairs[k].row >= na || pairs[k].col < 0 || pairs[k].col >= nb) {
            status = RVMON_INVALID;
            break;
        }
        unsigned char *row = used + pairs[k].row, *col = used + na + pairs[k].col;
        disjoint = !*row && !*col;
        *row = *col = 1;
    }
    scratch->used = mark;
    return status != RVMON_OK ? status : disjoint;
}

void
rvmon_largest(const rvmon_pair *pairs, rvmon_index n, double top[RVMON_ATTRIBUTES], rvmon_index at[RVMON_ATTRIBUTES])
{
    for (int m = 0; m < RVMON_ATTRIBUTES; m++) {
        top[m] = 0.0;
        at[m] = 0;
    }
    for (rvmon_index k = 0; k < n; k++) {
        for (int m = 0; m < RVMON_ATTRIBUTES; m++) {
            if (k == 0 || pairs[k].diff[m] > top[m]) {
                top[m] = pairs[k].diff[m];
                at[m] = k;
            }
        }
    }
}

/* ---- the exact matching's input ------------------------------------------------------------- */

/* The cells of the score matrix of n_pairs pairs among na rows and nb columns, at most: each of its rows and
 * columns holds a pair. */
static size_t
cells_at_most(rvmon_index n_pairs, rvmon_index na, rvmon_index nb)
{
    return (size_t)(na < n_pairs ? na : n_pairs) * (size_t)(nb < n_pairs ? nb : n_pairs);
}

size_t
rvmon_conflicts_scratch(rvmon_index n_pairs, rvmon_index na, rvmon_index nb)
{
    size_t cells = cells_at_most(n_pairs, na, nb);
    return room((size_t)(na + nb), sizeof(rvmon_index)) * 2 + room((size_t)n_pairs, sizeof(rvmon_index)) +
           room(cells, sizeof(double)) + room(cells, sizeof(rvmon_index));
}

int
rvmon_conflicts(const rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb, const unsigned char *inside_a,
                const unsigned char *inside_b, const double scale[RVMON_ATTRIBUTES], double score, rvmon_split *out,
                rvmon_arena *arena)
{
    memset(out, 0, sizeof *out);
    size_t mark = arena->used;
    rvmon_index *degree = rvmon_arena_take(arena, (size_t)(na + nb), sizeof(rvmon_index));
    rvmon_index *at = rvmon_arena_take(arena, (size_t)(na + nb), sizeof(rvmon_index));
    out->forced = rvmon_arena_take(arena, (size_t)n, sizeof(rvmon_index));
    if (degree == NULL || at == NULL || out->forced == NULL) {
        arena->used = mark;
        return RVMON_FULL;
    }
    for (rvmon_index i = 0; i < na + nb; i++) {
        degree[i] = 0;
        at[i] = -1;
    }
    for (rvmon_index k = 0; k < n; k++) {
        if (pairs[k].row < 0 || pairs[k].row >= na || pairs[k].col < 0 || pairs[k].col >= nb) {
            arena->used = mark;
            return RVMON_INVALID;
        }
        degree[pairs[k].row]++;
        degree[na + pairs[k].col]++;
    }
    rvmon_index *col_at = at + na;
    for (rvmon_index k = 0; k < n; k++) {
        if (degree[pairs[k].row] == 1 && degree[na + pairs[k].col] == 1) {
            out->forced[out->n_forced++] = k;
        }
        else {
            at[pairs[k].row] = col_at[pairs[k].col] = 0;
        }
    }
    for (rvmon_index i = 0; i < na; i++) {
        if (at[i] == 0) {
            at[i] = out->n_rows++;
        }
    }
    for (rvmon_index j = 0; j < nb; j++) {
        if (col_at[j] == 0) {
            col_at[j] = out->n_cols++;
        }
    }
    size_t cells = (size_t)out->n_rows * (size_t)out->n_cols;
    out->score = rvmon_arena_take(arena, cells, sizeof(double));
    out->position = rvmon_arena_take(arena, cells, sizeof(rvmon_index));
    if (out->score == NULL || out->position == NULL) {
        arena->used = mark;
        memset(out, 0, sizeof *out);
        return RVMON_FULL;
    }
    for (size_t x = 0; x < cells; x++) {
        out->score[x] = 0.0;
        out->position[x] = -1;
    }
    for (rvmon_index k = 0; k < n; k++) {
        const rvmon_pair *pair = pairs + k;
        if (degree[pair->row] == 1 && degree[na + pair->col] == 1) {
            continue;
        }
        const double *d = pair->diff;
        double closeness = ((d[0] * scale[0] + d[1] * scale[1]) + d[2] * scale[2]) + d[3] * scale[3];
        double covered = (double)(inside_a[pair->row] + inside_b[pair->col]);
        rvmon_index x = at[pair->row] * out->n_cols + col_at[pair->col];
        out->score[x] = covered * score - closeness;
        out->position[x] = k;
    }
    return RVMON_OK;
}

/* ---- the assignment ------------------------------------------------------------------------- */

/* Crouse's shortest augmenting path method (IEEE Trans. AES 52(4), 2016, pp. 1685-1686) with scipy's
 * conventions wherever equally good choices meet, so that both pick the same one among equally good
 * matchings. The problem has no more rows than columns (a tall matrix is transposed); its costs are
 * the negated scores (as scipy 1.8 and later take them, unshifted). Each row in turn grows its path
 * over the columns not yet reached, scanned from a list that starts in reverse order and fills each
 * gap with its last entry; the nearest column wins, and among equally near ones the last free one
 * scanned, else the first scanned. Reduced costs and dual updates are the same double operations in
 * the same order. */
typedef struct {
    rvmon_index m, n;        /* rows and columns of the problem: m <= n */
    double *cost;            /* m x n, row-major */
    double *u, *v, *reach;   /* row and column duals, the path length to each column */
    rvmon_index *path, *col_of, *row_of, *remaining;
    unsigned char *row_seen, *col_seen;
} lsap;

/* The sink column of the shortest augmenting path from row (its length in *length), or -1. */
static rvmon_index
lsap_path(lsap *p, rvmon_index row, double *length)
{
    rvmon_index n = p->n, left = n, i = row, sink = -1;
    double shortest = 0.0;
    for (rvmon_index k = 0; k < n; k++) {
        p->remaining[k] = n - 1 - k;
        p->reach[k] = INFINITY;
        p->col_seen[k] = 0;
    }
    memset(p->row_seen, 0, (size_t)p->m);
    while (sink < 0) { /* each pass takes one column off remaining: at most n passes */
        rvmon_index best = -1;
        double lowest = INFINITY;
        p->row_seen[i] = 1;
        for (rvmon_index k = 0; k < left; k++) {
            rvmon_index j = p->remaining[k];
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
        rvmon_index j = p->remaining[best];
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

static int
lsap_solve(lsap *p)
{
    rvmon_index m = p->m, n = p->n;
    for (rvmon_index k = 0; k < m; k++) {
        p->u[k] = 0.0;
        p->col_of[k] = -1;
    }
    for (rvmon_index k = 0; k < n; k++) {
        p->v[k] = 0.0;
        p->path[k] = -1;
        p->row_of[k] = -1;
    }
    for (rvmon_index row = 0; row < m; row++) {
        double length;
        rvmon_index j = lsap_path(p, row, &length);
        if (j < 0) {
            return RVMON_INVALID;
        }
        p->u[row] += length;
        for (rvmon_index i = 0; i < m; i++) {
            if (p->row_seen[i] && i != row) {
                p->u[i] += length - p->reach[p->col_of[i]];
            }
        }
        for (rvmon_index k = 0; k < n; k++) {
            if (p->col_seen[k]) {
                p->v[k] -= length - p->reach[k];
            }
        }
        for (rvmon_index steps = 0; steps <= m; steps++) { /* flip the path: each column on it takes the row before it */
            rvmon_index i = p->path[j], previous = p->col_of[i];
            p->row_of[j] = i;
            p->col_of[i] = j;
            if (i == row) {
                break;
            }
            j = previous;
        }
    }
    return RVMON_OK;
}

size_t
rvmon_assign_scratch(rvmon_index n_rows, rvmon_index n_cols)
{
    size_t m = (size_t)(n_rows < n_cols ? n_rows : n_cols), n = (size_t)(n_rows < n_cols ? n_cols : n_rows);
    return room(m * n + m + 2 * n, sizeof(double)) + room(m + 3 * n, sizeof(rvmon_index)) + room(m + n, 1);
}

int
rvmon_assign(const double *score, rvmon_index n_rows, rvmon_index n_cols, rvmon_index *cells, rvmon_index *count,
             rvmon_arena *scratch)
{
    *count = 0;
    if (n_rows <= 0 || n_cols <= 0) {
        return RVMON_OK;
    }
    lsap p;
    int transposed = n_cols < n_rows;
    p.m = transposed ? n_cols : n_rows;
    p.n = transposed ? n_rows : n_cols;
    size_t mark = scratch->used;
    p.cost = rvmon_arena_take(scratch, (size_t)(p.m * p.n + p.m + 2 * p.n), sizeof(double));
    p.path = rvmon_arena_take(scratch, (size_t)(p.m + 3 * p.n), sizeof(rvmon_index));
    p.row_seen = rvmon_arena_take(scratch, (size_t)(p.m + p.n), 1);
    if (p.cost == NULL || p.path == NULL || p.row_seen == NULL) {
        scratch->used = mark;
        return RVMON_FULL;
    }
    p.u = p.cost + p.m * p.n;
    p.v = p.u + p.m;
    p.reach = p.v + p.n;
    p.col_of = p.path + p.n;
    p.row_of = p.col_of + p.m;
    p.remaining = p.row_of + p.n;
    p.col_seen = p.row_seen + p.m;
    int status = RVMON_OK;
    for (rvmon_index i = 0; i < p.m && status == RVMON_OK; i++) {
        for (rvmon_index j = 0; j < p.n; j++) {
            double c = -(transposed ? score[j * n_cols + i] : score[i * n_cols + j]);
            if (!isfinite(c)) { /* NaN or an infinite score: the reference (scipy) refuses both */
                status = RVMON_INVALID;
                break;
            }
            p.cost[i * p.n + j] = c;
        }
    }
    if (status == RVMON_OK) {
        status = lsap_solve(&p);
    }
    if (status == RVMON_OK) {
        /* col_for_row[r]: the column of original row r, -1 if it has none (a tall matrix's extra rows) */
        rvmon_index *col_for_row = p.col_of;
        if (transposed) {
            col_for_row = p.remaining; /* free again, and n >= n_rows entries long */
            for (rvmon_index r = 0; r < n_rows; r++) {
                col_for_row[r] = -1;
            }
            for (rvmon_index w = 0; w < p.m; w++) {
                col_for_row[p.col_of[w]] = w;
            }
        }
        for (rvmon_index r = 0; r < n_rows; r++) {
            rvmon_index c = col_for_row[r];
            if (c >= 0 && score[r * n_cols + c] > 0) {
                cells[(*count)++] = r * n_cols + c;
            }
        }
    }
    scratch->used = mark;
    return status;
}

/* ---- a best matching ------------------------------------------------------------------------ */

size_t
rvmon_best_matching_scratch(rvmon_index n_pairs, rvmon_index na, rvmon_index nb)
{
    rvmon_index rows = na < n_pairs ? na : n_pairs, cols = nb < n_pairs ? nb : n_pairs; /* of the score matrix, at most */
    rvmon_index small = rows < cols ? rows : cols;
    return rvmon_conflicts_scratch(n_pairs, na, nb) + room((size_t)small, sizeof(rvmon_index)) +
           room((size_t)na, sizeof(rvmon_index)) + rvmon_assign_scratch(rows, cols);
}

int
rvmon_best_matching(const rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb,
                    const unsigned char *inside_a, const unsigned char *inside_b, const double scale[RVMON_ATTRIBUTES],
                    double score, rvmon_index *chosen, rvmon_index *count, rvmon_arena *scratch)
{
    *count = 0;
    size_t mark = scratch->used;
    rvmon_split split;
    int status = rvmon_conflicts(pairs, n, na, nb, inside_a, inside_b, scale, score, &split, scratch);
    if (status != RVMON_OK) {
        return status;
    }
    rvmon_index small = split.n_rows < split.n_cols ? split.n_rows : split.n_cols, n_cells = 0;
    rvmon_index *cells = rvmon_arena_take(scratch, (size_t)small, sizeof(rvmon_index));
    rvmon_index *row_pair = rvmon_arena_take(scratch, (size_t)na, sizeof(rvmon_index)); /* 1 + the pair of each row */
    if (cells == NULL || row_pair == NULL) {
        scratch->used = mark;
        return RVMON_FULL;
    }
    status = rvmon_assign(split.score, split.n_rows, split.n_cols, cells, &n_cells, scratch);
    if (status == RVMON_OK) {
        for (rvmon_index i = 0; i < na; i++) {
            row_pair[i] = 0;
        }
        for (rvmon_index k = 0; k < split.n_forced; k++) { /* in row order: each row occurs once in a matching */
            row_pair[pairs[split.forced[k]].row] = split.forced[k] + 1;
        }
        for (rvmon_index k = 0; k < n_cells; k++) {
            rvmon_index pair = split.position[cells[k]];
            row_pair[pairs[pair].row] = pair + 1;
        }
        for (rvmon_index i = 0; i < na; i++) {
            if (row_pair[i]) {
                chosen[(*count)++] = row_pair[i] - 1;
            }
        }
    }
    scratch->used = mark;
    return status;
}

/* ---- time alignment and 2.5D placement ------------------------------------------------------ */

int
rvmon_ego_motion(const rvmon_ego *states, rvmon_index n, rvmon_ns t0, rvmon_ns t1, double straight_turn,
                 double motion[3])
{
    if (n <= 0 || t1 <= t0) {
        return RVMON_INVALID;
    }
    rvmon_index last = n - 1, k = last; /* the state in force at t0 (else the first one known), from the newest */
    while (k > 0 && states[k].t > t0) {
        k--;
    }
    double x = 0.0, y = 0.0, yaw = 0.0;
    rvmon_ns t = t0;
    while (t < t1) { /* each pass ends at the next state's stamp or at t1: at most n passes */
        while (k < last && states[k + 1].t <= t) {
            k++;
        }
        double v = states[k].speed, w = states[k].yaw_rate;
        rvmon_ns end = (k < last && states[k + 1].t < t1) ? states[k + 1].t : t1;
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
    motion[0] = x;
    motion[1] = y;
    motion[2] = yaw;
    return RVMON_OK;
}

rvmon_row
rvmon_move_row(rvmon_row row, const rvmon_motion *motion, double gap, double dx, double dy, double c, double s)
{
    double x0 = row.x, y0 = row.y, ux = x0 - dx, uy = y0 - dy;
    int given_distance = 0;
    if (motion != NULL) {
        given_distance = motion->given_distance;
        if (motion->has_vx) {
            ux = x0 + motion->vx * gap - dx;
        }
        if (motion->has_vy) {
            uy = y0 + motion->vy * gap - dy;
        }
    }
    double x = c * ux + s * uy, y = c * uy - s * ux;
    double new_range = sqrt(x * x + y * y);
    rvmon_row moved = row; /* width, height and confidence stay: the same objects */
    moved.distance = given_distance ? row.distance + (new_range - sqrt(x0 * x0 + y0 * y0)) : new_range;
    moved.x = x;
    moved.y = y;
    return moved;
}

int
rvmon_place_box(const rvmon_camera *camera, double left, double top, double width, double height, double depth,
                rvmon_row *out)
{
    const rvmon_camera *k = camera;
    if (left < -k->tolerance || top < -k->tolerance || left + width > k->right || top + height > k->bottom) {
        return RVMON_INVALID;
    }
    double a = (left + width / 2 - k->cx) / k->fx;
    double b = (top + height / 2 - k->cy) / k->fy;
    double x = k->x + depth * (k->r00 - k->r01 * a - k->r02 * b), y = k->y + depth * (k->r10 - k->r11 * a - k->r12 * b);
    out->distance = sqrt(x * x + y * y);
    out->x = x;
    out->y = y;
    out->width = width * depth / k->fx;
    out->height = height * depth / k->fy;
    out->confidence = 0.0;
    return RVMON_OK;
}

/* ---- the structure of a JSON line ----------------------------------------------------------- */

/* With no backslash in the line every quote opens or closes a string, so the bytes inside strings
 * are the prefix parity of the quotes, sixteen bytes at a time (SSE2 where there is, a table
 * elsewhere). Outside strings only brackets, braces and colons matter: a colon follows its key (JSON
 * allows nothing but blanks between), which ends at the quote before it, and belongs to the innermost
 * open object. A key is compared with the earlier keys of its object only when one of them has its
 * length and last byte; equal keys are then equal bytes. */
#define JSON_MAX_DEPTH 64
#define JSON_MAX_KEYS 512

/* 1: a quote; 2: a colon, bracket or brace. */
static unsigned
json_class(unsigned char c)
{
    return c == '"' ? 1u : (c == ':' || c == '{' || c == '}' || c == '[' || c == ']') ? 2u : 0u;
}

/* For the len <= 16 bytes at s: bits of the quotes (*quotes) and of colons, brackets and braces. */
static unsigned
structural_bits(const char *s, size_t len, unsigned *quotes)
{
#ifdef RVMON_SSE2
    if (len == 16) {
        __m128i block = _mm_loadu_si128((const __m128i *)(const void *)s);
        *quotes = (unsigned)_mm_movemask_epi8(_mm_cmpeq_epi8(block, _mm_set1_epi8('"')));
        __m128i hits = _mm_or_si128(
            _mm_cmpeq_epi8(block, _mm_set1_epi8(':')),
            _mm_or_si128(_mm_or_si128(_mm_cmpeq_epi8(block, _mm_set1_epi8('{')), _mm_cmpeq_epi8(block, _mm_set1_epi8('}'))),
                         _mm_or_si128(_mm_cmpeq_epi8(block, _mm_set1_epi8('[')), _mm_cmpeq_epi8(block, _mm_set1_epi8(']')))));
        return (unsigned)_mm_movemask_epi8(hits);
    }
#endif
    unsigned bits = 0, q = 0;
    for (size_t k = 0; k < len; k++) {
        unsigned c = json_class((unsigned char)s[k]);
        q |= (unsigned)(c == 1u) << k;
        bits |= (unsigned)(c == 2u) << k;
    }
    *quotes = q;
    return bits;
}

static int
lowest_bit(unsigned bits)
{
#if defined(__GNUC__)
    return __builtin_ctz(bits);
#else
    int k = 0;
    while (!(bits & 1u)) {
        bits >>= 1;
        k++;
    }
    return k;
#endif
}

int
rvmon_plain_json(const char *s, size_t n)
{
    if (n == 0 || memchr(s, '\\', n) != NULL) {
        return 0;
    }
    char is_object[JSON_MAX_DEPTH + 1];
    int first_key[JSON_MAX_DEPTH + 1]; /* per open container: where its keys start in key_at */
    uint64_t seen[JSON_MAX_DEPTH + 1]; /* per open object: a bit per (length, last byte) of its keys */
    size_t key_at[JSON_MAX_KEYS], key_len[JSON_MAX_KEYS];
    int depth = 0, n_keys = 0;
    unsigned inside = 0; /* all ones while a string is open at a block's start */
    is_object[0] = 0;
    first_key[0] = 0;
    seen[0] = 0;
    for (size_t base = 0; base < n; base += 16) {
        unsigned quotes, bits = structural_bits(s + base, n - base < 16 ? n - base : 16, &quotes);
        unsigned in_string = quotes; /* prefix parity: set from an opening quote to before its closing one */
        in_string ^= in_string << 1;
        in_string ^= in_string << 2;
        in_string ^= in_string << 4;
        in_string ^= in_string << 8;
        in_string = (in_string ^ inside) & 0xFFFFu;
        inside = (in_string >> 15) & 1u ? 0xFFFFu : 0u; /* the parity after the block's last byte */
        bits &= ~in_string;
        while (bits != 0) {
            size_t at = base + (size_t)lowest_bit(bits);
            bits &= bits - 1;
            switch (s[at]) {
            case ':': {
                /* indices: no pointer ever leaves the line */
                ptrdiff_t close = (ptrdiff_t)at - 1, open;
                while (close >= 0 && s[close] != '"') { /* blanks between a key and its colon */
                    close--;
                }
                for (open = close - 1; open >= 0 && s[open] != '"'; open--) {
                }
                if (open < 0 || !is_object[depth]) {
                    return 0;
                }
                size_t len = (size_t)(close - open - 1);
                uint64_t bit = (uint64_t)1 << ((len * 7 + (unsigned char)s[close - 1]) & 63);
                if (seen[depth] & bit) {
                    for (int k = first_key[depth]; k < n_keys; k++) {
                        if (key_len[k] == len && memcmp(s + key_at[k], s + open + 1, len) == 0) {
                            return 0;
                        }
                    }
                }
                if (n_keys == JSON_MAX_KEYS) {
                    return 0;
                }
                seen[depth] |= bit;
                key_at[n_keys] = (size_t)open + 1;
                key_len[n_keys] = len;
                n_keys++;
                break;
            }
            case '{':
            case '[':
                if (depth == JSON_MAX_DEPTH) {
                    return 0;
                }
                depth++;
                is_object[depth] = s[at] == '{';
                first_key[depth] = n_keys;
                seen[depth] = 0;
                break;
            default: /* a closing bracket or brace */
                if (depth == 0) {
                    return 0;
                }
                n_keys = first_key[depth];
                depth--;
                break;
            }
        }
    }
    return depth == 0 && !inside;
}

/* ---- point-based temporal automata ---------------------------------------------------------- */

int
rvmon_compare(int op, double x, double c)
{
    switch (op) {
    case RVMON_LT: return x < c;
    case RVMON_LE: return x <= c;
    case RVMON_GT: return x > c;
    case RVMON_GE: return x >= c;
    case RVMON_EQ: return x == c;
    default: return x != c;
    }
}

const rvmon_window *
rvmon_window_at(const rvmon_windows *w, rvmon_index m)
{
    return &w->items[(w->head + m) % w->capacity];
}

static int
has_windows(int kind)
{
    return kind == RVMON_T_ONCE_WINDOW || kind == RVMON_T_HISTORICALLY_WINDOW || kind == RVMON_T_SINCE;
}

int
rvmon_temporal_check(const rvmon_tnode *node, rvmon_index k)
{
    int kind = node->kind;
    if (kind < 0 || kind >= RVMON_T_KINDS || node->a >= k || node->b >= k) {
        return RVMON_INVALID;
    }
    int needs_a = kind != RVMON_T_ATOM && kind != RVMON_T_COMPARE && kind != RVMON_T_CONST;
    int needs_b = kind == RVMON_T_AND || kind == RVMON_T_OR || kind == RVMON_T_IMPLIES || kind == RVMON_T_SINCE;
    if ((needs_a && node->a < 0) || (needs_b && node->b < 0)) {
        return RVMON_INVALID;
    }
    if (node->low < 0 || (!node->high_none && node->high < node->low)) {
        return RVMON_INVALID;
    }
    if (node->low > RVMON_NS_LIMIT || (!node->high_none && node->high > RVMON_NS_LIMIT)) {
        return RVMON_RANGE;
    }
    return RVMON_OK;
}

void
rvmon_temporal_reset(rvmon_tnode *nodes, rvmon_index n)
{
    for (rvmon_index k = 0; k < n; k++) {
        rvmon_tnode *node = &nodes[k];
        node->value = node->inner = node->seen = node->previous = node->has_last = 0;
        node->last = 0;
        node->windows.head = node->windows.count = 0;
    }
}

int
rvmon_temporal_room(const rvmon_tnode *nodes, rvmon_index n)
{
    for (rvmon_index k = 0; k < n; k++) {
        if (has_windows(nodes[k].kind) && nodes[k].windows.count >= nodes[k].windows.capacity) {
            return 0;
        }
    }
    return 1;
}

/* _Windows.add: [lo, hi] (open: unbounded) produced at tau; merges into the last window it touches. */
static void
windows_add(rvmon_windows *w, rvmon_ns lo, rvmon_ns hi, int open, rvmon_ns tau)
{
    if (w->count) {
        rvmon_window *last = &w->items[(w->head + w->count - 1) % w->capacity];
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
            return;
        }
    }
    rvmon_window *slot = &w->items[(w->head + w->count) % w->capacity]; /* the caller checked the room */
    slot->lo = lo;
    slot->hi = hi;
    slot->open = open;
    slot->first = slot->last = tau;
    w->count++;
}

/* _Windows.holds: drops the windows that ended before t; whether the first one has begun. */
static char
windows_hold(rvmon_windows *w, rvmon_ns t)
{
    while (w->count && !w->items[w->head].open && w->items[w->head].hi < t) {
        w->head = (w->head + 1) % w->capacity;
        w->count--;
    }
    return w->count && w->items[w->head].lo <= t;
}

int
rvmon_temporal_step(rvmon_tnode *nodes, rvmon_index n, rvmon_ns t, const char *truth, char *value)
{
    if (t > RVMON_NS_LIMIT || t < -RVMON_NS_LIMIT) {
        return RVMON_RANGE;
    }
    if (!rvmon_temporal_room(nodes, n)) {
        return RVMON_FULL;
    }
    for (rvmon_index k = 0; k < n; k++) {
        rvmon_tnode *node = &nodes[k];
        char a = node->a >= 0 ? nodes[node->a].value : 0, b = node->b >= 0 ? nodes[node->b].value : 0;
        switch (node->kind) {
        case RVMON_T_ATOM:
        case RVMON_T_COMPARE:
            node->value = truth[k] != 0;
            break;
        case RVMON_T_CONST:
            node->value = node->constant != 0;
            break;
        case RVMON_T_NOT:
            node->value = !a;
            break;
        case RVMON_T_AND:
            node->value = a && b;
            break;
        case RVMON_T_OR:
            node->value = a || b;
            break;
        case RVMON_T_IMPLIES:
            node->value = !a || b;
            break;
        case RVMON_T_PREV:
            node->value = node->seen && node->previous;
            node->seen = 1;
            node->previous = a;
            break;
        case RVMON_T_ONCE_EVER:
            if (a) {
                node->last = t;
                node->has_last = 1;
            }
            node->value = node->has_last;
            break;
        case RVMON_T_ONCE_SINCE:
            if (a && !node->has_last) {
                node->last = t;
                node->has_last = 1;
            }
            node->value = node->has_last && t - node->last >= node->low;
            break;
        case RVMON_T_ONCE_WINDOW:
            if (a) {
                windows_add(&node->windows, t + node->low, t + node->high, 0, t);
            }
            node->value = windows_hold(&node->windows, t);
            break;
        case RVMON_T_HISTORICALLY_EVER:
            if (!a && (node->low == 0 || !node->has_last)) {
                node->last = t;
                node->has_last = 1;
            }
            node->inner = node->has_last && t - node->last >= node->low;
            node->value = !node->inner;
            break;
        case RVMON_T_HISTORICALLY_WINDOW:
            if (!a) {
                windows_add(&node->windows, t + node->low, t + node->high, 0, t);
            }
            node->inner = windows_hold(&node->windows, t);
            node->value = !node->inner;
            break;
        case RVMON_T_SINCE:
            if (!a) {
                node->windows.head = node->windows.count = 0;
            }
            if (b) {
                windows_add(&node->windows, t + node->low, node->high_none ? 0 : t + node->high, node->high_none, t);
            }
            node->value = windows_hold(&node->windows, t);
            break;
        default:
            break;
        }
    }
    *value = n > 0 ? nodes[n - 1].value : 0;
    return RVMON_OK;
}
