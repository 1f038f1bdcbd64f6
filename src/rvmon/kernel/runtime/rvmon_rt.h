/* rvmon_rt: the arithmetic of rvmon's per-list step, in pure C99.
 *
 * This is the implementation that runs; the Python code of rvmon (rvmon.kernel.reference and the
 * modules it names) is the definition, and the back-to-back tests hold each function below to it,
 * bit for bit. The CPython binding (../_binding.c) and the generated vehicle monitors both link this
 * file, so it is written for a safety reader:
 *
 * - C99 and its freestanding headers plus <math.h> (sqrt, fabs, sin, cos, atan2, hypot, rint, trunc);
 *   no heap, no I/O, no global mutable state, no recursion; every loop is bounded by its arguments.
 * - Scratch memory comes from the caller, as an arena (rvmon_arena) over a buffer of the size the
 *   *_scratch functions state for the capacities in use; running out is a status, never a crash.
 * - Compile with -ffp-contract=off (no fused multiply-add): each double operation is the one the
 *   definition performs, in its order, so the results are the same bits.
 * - Where a result could differ from the definition in the last bit (atan2 and hypot near a zone's
 *   edge; a decimal rounding tie), the function says RVMON_UNDECIDED and the caller asks the
 *   definition. The binding does; a generated monitor treats it as its documented fallback.
 *
 * Frames and units: ISO 8855 vehicle frame at the rear axle, metres, radians, seconds as doubles,
 * stamps as integer nanoseconds (rvmon_ns).
 */
#ifndef RVMON_RT_H
#define RVMON_RT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Statuses: 0 is success; positive values are answers; negative ones are refusals. */
#define RVMON_OK 0
#define RVMON_UNDECIDED 1    /* the definition must decide (see above) */
#define RVMON_FULL (-1)      /* a caller-provided buffer or arena is too small */
#define RVMON_INVALID (-2)   /* an argument is out of its documented domain (NaN score, index, order) */
#define RVMON_RANGE (-3)     /* a stamp or bound beyond RVMON_NS_LIMIT */

typedef ptrdiff_t rvmon_index;
typedef int64_t rvmon_ns;

/* |stamps| and window bounds the automata accept: t + bound never leaves 64 bits. */
#define RVMON_NS_LIMIT ((rvmon_ns)1 << 61)

/* ---- scratch memory ------------------------------------------------------------------------- */

/* A bump allocator over caller memory: what a function takes it gives back before it returns. */
typedef struct {
    unsigned char *base;
    size_t size, used;
} rvmon_arena;

void rvmon_arena_init(rvmon_arena *arena, void *memory, size_t size);
/* count items of size bytes, aligned for any scalar type; NULL when the arena cannot hold them. */
void *rvmon_arena_take(rvmon_arena *arena, size_t count, size_t size);

/* ---- objects -------------------------------------------------------------------------------- */

/* One object of a list in the vehicle frame: range (or given distance), position, box size, confidence. */
typedef struct {
    double distance, x, y, width, height, confidence;
} rvmon_row;

/* The range of a point, sqrt(x*x + y*y), as ObjectList.from_event computes a distance not given. */
double rvmon_range(double x, double y);

/* The indices of the rows whose confidence is at or above floor, in order; their count. */
rvmon_index rvmon_kept(const rvmon_row *rows, rvmon_index n, double floor, rvmon_index *out);

/* ---- rounding ------------------------------------------------------------------------------- */

/* round(value, 6) as Python gives it (ties to even on the exact decimal): RVMON_OK with *out, or
 * RVMON_UNDECIDED where only an exact decimal conversion decides (|value| >= 2^40 / 1e6 or a tie
 * within 1e-3 of a micro-unit's half). NaN and infinities round to themselves. */
int rvmon_round6(double value, double *out);

/* ---- zones of the region of interest ------------------------------------------------------- */

/* RegionOfInterest's precomputed tests (rvmon.monitor.safe_zone): the reach circle, the path's
 * clear and focus stretches and half-widths; a curved path adds its centre, start direction,
 * radius, side and wrap angle; special: zone_of treats this ROI apart (undecided everywhere). */
typedef struct {
    double x0, reach_squared;
    int reverse;
    double clear_end, focus_start, focus_end, clear_half_width, focus_half_width;
    int curved;
    double cx, cy, vx, vy, radius;
    int left;
    double wrap;
    int special;
} rvmon_roi;

#define RVMON_OUTSIDE 0
#define RVMON_CLEAR 1
#define RVMON_FOCUS 2

/* The zone of the point (x, y): RVMON_OUTSIDE, RVMON_CLEAR, RVMON_FOCUS, or -1 (undecided). */
int rvmon_zone(const rvmon_roi *roi, double x, double y);

/* ---- compatible pairs and the matching ------------------------------------------------------ */

/* The differences of a pair: distance, position (Euclidean), width, height. */
#define RVMON_ATTRIBUTES 4

typedef struct {
    rvmon_index row, col;
    double diff[RVMON_ATTRIBUTES];
} rvmon_pair;

/* The compatible pairs of one block, mine[0..n_mine) x theirs[0..n_theirs) (row indices of a and
 * b), in that order, appended to out[*count..capacity): each difference within its limit (the
 * tolerance included) and, with same_class, equal class codes. RVMON_FULL when capacity is short. */
int rvmon_block_pairs(const rvmon_row *a, const long *codes_a, const rvmon_row *b, const long *codes_b,
                      const rvmon_index *mine, rvmon_index n_mine, const rvmon_index *theirs, rvmon_index n_theirs,
                      const double limit[RVMON_ATTRIBUTES], int same_class, rvmon_pair *out, rvmon_index capacity,
                      rvmon_index *count);

/* Sorts pairs into increasing (row, col) order (rows below na, columns below nb): 1 when no row and
 * no column occurs twice (the matching is forced), 0 when one does, RVMON_FULL or RVMON_INVALID. */
int rvmon_sort_pairs(rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb, rvmon_arena *scratch);
size_t rvmon_sort_pairs_scratch(rvmon_index na, rvmon_index nb);

/* Per attribute, the largest difference of pairs[0..n) (n > 0) and the first pair having it. */
void rvmon_largest(const rvmon_pair *pairs, rvmon_index n, double top[RVMON_ATTRIBUTES], rvmon_index at[RVMON_ATTRIBUTES]);

/* The exact matching's input (matching._best_positions_lists): the positions of the pairs isolated
 * at both ends (forced, in pair order), and over the other pairs' distinct rows and columns, in
 * increasing order, the n_rows x n_cols score matrix (covered * score - closeness, with closeness =
 * ((d0*s0 + d1*s1) + d2*s2) + d3*s3 and covered the number of the pair's ends inside) and the
 * position of the pair at each cell (-1: none), both row-major. Arrays taken from the arena. */
typedef struct {
    rvmon_index *forced, n_forced, n_rows, n_cols, *position;
    double *score;
} rvmon_split;

int rvmon_conflicts(const rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb, const unsigned char *inside_a,
                    const unsigned char *inside_b, const double scale[RVMON_ATTRIBUTES], double score, rvmon_split *out,
                    rvmon_arena *arena);
size_t rvmon_conflicts_scratch(rvmon_index n_pairs, rvmon_index na, rvmon_index nb);

/* The cells (row * n_cols + col) of the maximum-score assignment of an n_rows x n_cols score matrix
 * whose score is positive, in row order, into cells[] (room for min(n_rows, n_cols)), chosen among
 * equally good ones exactly as scipy.optimize.linear_sum_assignment(score, maximize=True) chooses;
 * *count their number. RVMON_INVALID for NaN or infinite scores or no finite assignment. */
int rvmon_assign(const double *score, rvmon_index n_rows, rvmon_index n_cols, rvmon_index *cells, rvmon_index *count,
                 rvmon_arena *scratch);
size_t rvmon_assign_scratch(rvmon_index n_rows, rvmon_index n_cols);

/* A best matching over sorted pairs that are not disjoint (matching._matched): the forced pairs and
 * the exact assignment of the others, in row order, their positions in pairs[] into chosen[] (room
 * for min(na, nb)); *count their number. inside_a / inside_b: masks of the inside rows / columns. */
int rvmon_best_matching(const rvmon_pair *pairs, rvmon_index n, rvmon_index na, rvmon_index nb,
                        const unsigned char *inside_a, const unsigned char *inside_b, const double scale[RVMON_ATTRIBUTES],
                        double score, rvmon_index *chosen, rvmon_index *count, rvmon_arena *scratch);
size_t rvmon_best_matching_scratch(rvmon_index n_pairs, rvmon_index na, rvmon_index nb);

/* ---- time alignment and 2.5D placement ------------------------------------------------------ */

/* An ego state: its stamp, speed (m/s) and yaw rate (rad/s). */
typedef struct {
    rvmon_ns t;
    double speed, yaw_rate;
} rvmon_ego;

/* The vehicle's motion (dx, dy, dyaw) from t0 to t1 over states[0..n) in time order (n > 0,
 * t0 < t1; alignment.EgoHistory.shift): each state holds until the next; before the first, the first. */
int rvmon_ego_motion(const rvmon_ego *states, rvmon_index n, rvmon_ns t0, rvmon_ns t1, double straight_turn,
                     double motion[3]);

/* What an object says of its own motion (ObjectList.motion): velocity components where given, and
 * whether its distance is its own (then moved by the change of range) rather than its range. */
typedef struct {
    int has_vx, has_vy, given_distance;
    double vx, vy;
} rvmon_motion;

/* A row at the evaluation time (alignment.Mover.move): its own velocity over gap seconds, the
 * vehicle's shift (dx, dy) and rotation (c = cos dyaw, s = sin dyaw); motion NULL: static. */
rvmon_row rvmon_move_row(rvmon_row row, const rvmon_motion *motion, double gap, double dx, double dy, double c, double s);

/* A camera's intrinsics and mounting (camera.CameraModel): image size, tolerance, focal lengths,
 * principal point, position and the rows of its rotation used by the placement. */
typedef struct {
    double right, bottom, tolerance, fx, fy, cx, cy, x, y, r00, r01, r02, r10, r11, r12;
} rvmon_camera;

/* An image box (left, top, width, height in pixels) at depth metres, placed in the vehicle frame
 * (CameraModel.place_all): RVMON_OK with *out (confidence left to the caller), or RVMON_INVALID when
 * the box leaves the image. */
int rvmon_place_box(const rvmon_camera *camera, double left, double top, double width, double height, double depth,
                    rvmon_row *out);

/* ---- the structure of a JSON line ----------------------------------------------------------- */

/* 1 when a JSON line (already decoded by a conforming parser) surely nests at most 64 deep and gives
 * no key twice in one object; 0 leaves it to the definition (json_structure.structure_problem). */
int rvmon_plain_json(const char *text, size_t n);

/* ---- point-based temporal automata (rvmon.temporal.stepping) -------------------------------- */

enum {
    RVMON_T_ATOM, RVMON_T_COMPARE, RVMON_T_CONST, RVMON_T_NOT, RVMON_T_AND, RVMON_T_OR, RVMON_T_IMPLIES, RVMON_T_PREV,
    RVMON_T_ONCE_EVER, RVMON_T_ONCE_SINCE, RVMON_T_ONCE_WINDOW, RVMON_T_HISTORICALLY_EVER, RVMON_T_HISTORICALLY_WINDOW,
    RVMON_T_SINCE, RVMON_T_KINDS
};

/* Comparisons of a signal with a constant. */
enum { RVMON_LT, RVMON_LE, RVMON_EQ, RVMON_NE, RVMON_GT, RVMON_GE };
/* x op c for a number x that is not NaN. */
int rvmon_compare(int op, double x, double c);

/* A window [lo, hi] (open: unbounded above) of instants at which an operator holds, produced by
 * the instants first..last. */
typedef struct {
    rvmon_ns lo, hi;
    int open;
    rvmon_ns first, last;
} rvmon_window;

/* A ring of windows over caller memory. */
typedef struct {
    rvmon_window *items;
    rvmon_index head, count, capacity;
} rvmon_windows;

/* One node of a formula's network, children first: kind, inputs a and b (earlier nodes, -1: none),
 * a constant's truth, the interval [low, high] (high_none: unbounded), and the automaton's state. */
typedef struct {
    int kind;
    rvmon_index a, b;
    int constant;
    rvmon_ns low, high;
    int high_none;
    char value, inner, seen, previous, has_last;
    rvmon_ns last;
    rvmon_windows windows;
} rvmon_tnode;

/* RVMON_OK when the node is well formed at position k (inputs earlier, 0 <= low <= high <= limit). */
int rvmon_temporal_check(const rvmon_tnode *node, rvmon_index k);
/* Back to the empty trace. */
void rvmon_temporal_reset(rvmon_tnode *nodes, rvmon_index n);
/* One instant t: truth[k] is the value of each atom and comparison node k, read before any state
 * changes; *value the formula's truth (the last node's). RVMON_FULL when a node's windows have no
 * free slot (each step adds at most one per node: keep one free, rvmon_temporal_room), RVMON_RANGE
 * for |t| > RVMON_NS_LIMIT; the nodes are then unchanged. */
int rvmon_temporal_step(rvmon_tnode *nodes, rvmon_index n, rvmon_ns t, const char *truth, char *value);
/* 1 when every window node has a free slot for the next step. */
int rvmon_temporal_room(const rvmon_tnode *nodes, rvmon_index n);
/* Window m (0 = oldest) of a ring. */
const rvmon_window *rvmon_window_at(const rvmon_windows *windows, rvmon_index m);

#ifdef __cplusplus
}
#endif

#endif /* RVMON_RT_H */
