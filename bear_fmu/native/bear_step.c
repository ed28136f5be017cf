/* The one step of a bear-fmu building model in portable C: see bear_step.h.
 *
 * The readable reference is the numpy code this mirrors, operation for operation where the order of floating
 * point operations matters: bear_fmu/model/step.py (Step.vector, Step._occupant_heat) and
 * bear_fmu/model/gains.py (EnvelopeGains.fill, _film_heat, _radiant_heat, _people_in_hour). Parity tests
 * (tests/test_cstep.py) hold the two together.
 */
#include "bear_step.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* AVX2 clones of the hot loops, chosen at run time, where the compiler can make them (GCC and Clang on x86-64):
 * the same operations in the same order as the baseline's, so the same numbers. BEAR_BASELINE_ONLY builds
 * without them (tests/test_cstep.py compares the two). */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(BEAR_BASELINE_ONLY)
#define BEAR_AVX2 1
#else
#define BEAR_AVX2 0
#endif

#if BEAR_AVX2
static int has_avx2(void)
{
    static int avx2 = -1;
    if (avx2 < 0)
        avx2 = __builtin_cpu_supports("avx2") ? 1 : 0;
    return avx2;
}
/* name's AVX2 clone where the processor has AVX2, else its baseline (both made from one body) */
#define CHOSEN(name) (has_avx2() ? name##_avx2 : name##_baseline)
#else
#define CHOSEN(name) name##_baseline
#endif

#define NAME_BYTES 24
#define HEAD_BYTES 16
#define ENTRY_BYTES 48
#define HOUR_S 3600.0
#define KELVIN 273.15
#define RADIANT_LO (-30.0) /* degC: gains.RADIANT_RANGE */
#define RADIANT_HI 150.0
#define H_CONV_MIN 0.1 /* W/m2K: envelope.H_CONV_MIN */
#define MODAL_CACHE 32 /* step sizes whose modal factors are kept (recomputing one costs n exponentials) */
#define PADE_CACHE 4   /* step sizes whose Pade F is kept */
#define BLOCK 8 /* copies of a batch sharing each pass over a matrix (their vectors fit in L1 beside a column;
                 * a sparse row's lanes, csr_copies) */
#define RAMP_SERIES 1e-2 /* |lambda dt| below which the ramp's factor is its series (discretize._SERIES) */

/* occupancy.py: EnergyPlus's sensible heat polynomial */
#define C1 6.461927
#define C2 0.946892
#define C3 0.0000255737
#define C4 7.139322
#define C5 (-0.0627909)
#define C6 0.0000589172
#define C7 (-0.19855)
#define C8 0.000940018
#define C9 (-0.00000149532)

typedef struct {
    double dt;
    double *a; /* modal: exp(lambda dt), phi and the ramp's phi (3n); Pade: F^T (wide x n) or G^T (cols x n) */
    unsigned long used;
} cached;

/* The ideal controller's workspace (band_ready): the zones' response b_t (m x m, transposed: b_t[j * m + i] is
 * zone i's change per W at zone j) and its solve, what one more W changes in z's air and films, the free end
 * state (n). */
typedef struct {
    double *b_t, *a, *rhs, *target, *more, *d_air, *d_film, *free_t;
    int *idx;
    int32_t *zone_films, *zone_first; /* the inside films zone by zone (ascending), zone a's from zone_first[a] */
    unsigned char *on;
} band_work;

/* A sparse matrix in compressed rows, as block.py's _csr writes it. */
typedef struct {
    const int32_t *indptr, *indices;
    const double *data;
    int32_t *order; /* the rows by their entry count: rows of one length in a run, whose loops the branch predictor
                     * learns (in the block's order, the end of each row's loop was a mispredicted branch) */
} csr;

struct bear_model {
    char error[512];
    const unsigned char *block;
    size_t block_size;
    int count;
    int n, m, size, physics, n_held;
    int wide, tail; /* the compact step vector [x, weather, q_nl, heat per node] has wide = 2n + 4 entries; tail =
                     * size - n - 4 heat entries of z map to its last n through the heat map */
    csr heat; /* the heat map: z's heat entries -> heat per state node */
    int off[BEAR_N_BLOCKS], len[BEAR_N_BLOCKS];
    const double *full_occ, *spread, *held_dt, *held_Phi;
    csr D; /* [A | Bc] (n x wide) sparse: the compact vector's derivative dx/dt = D zc */
    const double *lam, *V, *Vinv, *Q;
    /* envelope */
    int envelope, has_sun, has_solar, has_sched, shared_hours;
    int solar_hours, n_sun;
    const double *sun_h;
    int n_rows, prefix;
    csr face; /* the faces' and radiant stars' temperatures from z up to the sources */
    int n_c, n_in, n_r, n_stars;
    const int32_t *films_air;
    const double *film_area, *film_nominal, *film_g, *walton, *link_area, *link_eps, *link_hr, *star_g;
    const double *film_eps, *film_hr, *forced;
    const double *g_air;
    csr H; /* the air nodes' own balance T_0 from z */
    int n_hours;
    const double *gains_h, *occupants_h, *activity_h, *people_poly, *f_rad, *sky_h, *dg_h;
    unsigned char *occupied;
    double *f_conv;
    int n_vent;
    const int32_t *vent_zone;
    const double *vent_limits, *vent_g, *vent_discharge, *vent_stack;
    /* the products' matrices transposed (column j of F contiguous), so that x' = F z is a sum of scaled columns
     * that vectorises and skips z's zeros (nights, no occupants) */
    double *held_PhiT, *Vinv_T, *Q_T, *V_T;
    /* workspace */
    double *z, *zc, *lanes, *t_nodes, *s, *root, *across, *zone_a, *zone_b, *zone_c, *airflow, *y1, *y2, *y3;
    double *z_end, *zc_end, *x_held, *x_end; /* a first-order hold's end vector, F z and the end state; the
                                               * ideal step's heated change of zc and its product too */
    cached modal_cache[MODAL_CACHE], pade_cache[PADE_CACHE], ramp_cache[PADE_CACHE];
    band_work band; /* allocated on the controller's first use */
    unsigned long clock;
};

static int fail(bear_model *md, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(md->error, sizeof md->error, fmt, args);
    va_end(args);
    return 1;
}

static uint32_t read_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint64_t read_u64(const unsigned char *p)
{
    return (uint64_t)read_u32(p) | (uint64_t)read_u32(p + 4) << 32;
}

/* The entry `name` of type kind (0 float64, 1 int32) with rows x cols elements (-1: any); NULL if absent. A
 * present entry of the wrong type or shape, or outside the block, sets the error and *bad. */
static const void *entry(bear_model *md, const char *name, uint32_t kind, long rows, long cols, int *bad)
{
    for (int i = 0; i < md->count; i++) {
        const unsigned char *e = md->block + HEAD_BYTES + (size_t)i * ENTRY_BYTES;
        if (strncmp((const char *)e, name, NAME_BYTES) != 0)
            continue;
        uint32_t type = read_u32(e + 24), r = read_u32(e + 28), c = read_u32(e + 32);
        uint64_t offset = read_u64(e + 40), bytes = (uint64_t)r * c * (type == 0 ? 8u : 4u);
        if (type != kind || (rows >= 0 && (long)r != rows) || (cols >= 0 && (long)c != cols)) {
            *bad = fail(md, "data block entry '%s' is %s %ux%u, expected %s %ldx%ld", name,
                        type == 0 ? "float64" : "int32", r, c, kind == 0 ? "float64" : "int32", rows, cols);
            return NULL;
        }
        if (offset % 8 != 0 || offset > md->block_size || bytes > md->block_size - offset) {
            *bad = fail(md, "data block entry '%s' lies outside the block", name);
            return NULL;
        }
        return md->block + offset;
    }
    return NULL;
}

static const void *required(bear_model *md, const char *name, uint32_t kind, long rows, long cols, int *bad)
{
    const void *p = entry(md, name, kind, rows, cols, bad);
    if (p == NULL && !*bad)
        *bad = fail(md, "data block lacks entry '%s'", name);
    return p;
}

static long entry_rows(bear_model *md, const char *name)
{
    for (int i = 0; i < md->count; i++) {
        const unsigned char *e = md->block + HEAD_BYTES + (size_t)i * ENTRY_BYTES;
        if (strncmp((const char *)e, name, NAME_BYTES) == 0)
            return (long)read_u32(e + 28);
    }
    return -1;
}

static double *alloc(size_t count, int *bad)
{
    double *p = calloc(count ? count : 1, sizeof(double));
    if (p == NULL)
        *bad = 1;
    return p;
}

/* t (cols x rows) = a (rows x cols) transposed, row-major. */
static void transpose(const double *a, double *t, int rows, int cols)
{
    for (int i = 0; i < rows; i++)
        for (int j = 0; j < cols; j++)
            t[(size_t)j * rows + i] = a[(size_t)i * cols + j];
}

/* The matrix `name` of `rows` rows and `cols` columns in compressed rows (entries name_indptr, name_indices,
 * name_data), checked; `what` names it in messages. */
/* order (count): 0 .. count - 1 stably sorted by key (each in [0, buckets)); first (buckets + 1, NULL: not
 * wanted): where each key's run starts in order, first[buckets] = count. 1 if out of memory. */
static int sort_by_key(const int32_t *key, int count, int buckets, int32_t *order, int32_t *first)
{
    int32_t *start = calloc((size_t)buckets + 1, sizeof(int32_t));
    if (start == NULL)
        return 1;
    for (int i = 0; i < count; i++)
        start[key[i] + 1]++;
    for (int b = 0; b < buckets; b++)
        start[b + 1] += start[b];
    if (first != NULL)
        memcpy(first, start, ((size_t)buckets + 1) * sizeof(int32_t));
    for (int i = 0; i < count; i++)
        order[start[key[i]]++] = i;
    free(start);
    return 0;
}

static int open_csr(bear_model *md, const char *name, const char *what, int rows, int cols, csr *out)
{
    char key[NAME_BYTES + 16];
    int bad = 0;
    snprintf(key, sizeof key, "%s_indptr", name);
    out->indptr = required(md, key, 1, rows + 1, 1, &bad);
    if (bad)
        return 1;
    long nnz = out->indptr[rows];
    if (nnz < 0)
        return fail(md, "data block: %s rows out of order", what);
    snprintf(key, sizeof key, "%s_indices", name);
    out->indices = required(md, key, 1, nnz, 1, &bad);
    snprintf(key, sizeof key, "%s_data", name);
    out->data = required(md, key, 0, nnz, 1, &bad);
    if (bad)
        return 1;
    for (int r = 0; r < rows; r++)
        if (out->indptr[r] < 0 || out->indptr[r] > out->indptr[r + 1])
            return fail(md, "data block: %s rows out of order", what);
    for (long k = 0; k < nnz; k++)
        if (out->indices[k] < 0 || out->indices[k] >= cols)
            return fail(md, "data block: %s column %d out of range", what, out->indices[k]);
    int32_t longest = 0, *length = malloc(((size_t)rows + 1) * sizeof(int32_t));
    out->order = malloc(((size_t)rows + 1) * sizeof(int32_t));
    for (int r = 0; length != NULL && r < rows; r++) {
        length[r] = out->indptr[r + 1] - out->indptr[r];
        longest = length[r] > longest ? length[r] : longest;
    }
    bad = length == NULL || out->order == NULL || sort_by_key(length, rows, longest + 1, out->order, NULL);
    free(length);
    return bad ? fail(md, "out of memory") : 0;
}

/* Row r of a sparse matrix times x, in four partial sums: one sum would wait on each addition's latency (a
 * row's products are independent), which made these rows a third of an envelope step. */
static double csr_row(const csr *a, int r, const double *x)
{
    double acc0 = 0.0, acc1 = 0.0, acc2 = 0.0, acc3 = 0.0;
    int32_t e = a->indptr[r], end = a->indptr[r + 1];
    for (; e + 4 <= end; e += 4) {
        acc0 += a->data[e] * x[a->indices[e]];
        acc1 += a->data[e + 1] * x[a->indices[e + 1]];
        acc2 += a->data[e + 2] * x[a->indices[e + 2]];
        acc3 += a->data[e + 3] * x[a->indices[e + 3]];
    }
    for (; e < end; e++)
        acc0 += a->data[e] * x[a->indices[e]];
    return (acc0 + acc1) + (acc2 + acc3);
}

/* The copies' products of a sparse matrix's rows share each entry's load: x's columns interleaved copy by copy
 * (BLOCK lanes, `lanes`), every copy's sum that of csr_row in the same order, so the same numbers. */
#define CSR_LANES_BODY                                                                                         \
    {                                                                                                          \
        for (int i = 0; i < rows; i++) {                                                                       \
            int r = a->order[i];                                                                               \
            double acc0[BLOCK] = {0.0}, acc1[BLOCK] = {0.0}, acc2[BLOCK] = {0.0}, acc3[BLOCK] = {0.0};         \
            int32_t e = a->indptr[r], end = a->indptr[r + 1];                                                  \
            for (; e + 4 <= end; e += 4) {                                                                     \
                const double *restrict x0 = xt + (size_t)a->indices[e] * BLOCK,                                \
                                       *restrict x1 = xt + (size_t)a->indices[e + 1] * BLOCK,                  \
                                       *restrict x2 = xt + (size_t)a->indices[e + 2] * BLOCK,                  \
                                       *restrict x3 = xt + (size_t)a->indices[e + 3] * BLOCK;                  \
                double d0 = a->data[e], d1 = a->data[e + 1], d2 = a->data[e + 2], d3 = a->data[e + 3];         \
                for (int l = 0; l < BLOCK; l++) {                                                              \
                    acc0[l] += d0 * x0[l];                                                                     \
                    acc1[l] += d1 * x1[l];                                                                     \
                    acc2[l] += d2 * x2[l];                                                                     \
                    acc3[l] += d3 * x3[l];                                                                     \
                }                                                                                              \
            }                                                                                                  \
            for (; e < end; e++) {                                                                             \
                const double *restrict x0 = xt + (size_t)a->indices[e] * BLOCK;                                \
                double d0 = a->data[e];                                                                        \
                for (int l = 0; l < BLOCK; l++)                                                                \
                    acc0[l] += d0 * x0[l];                                                                     \
            }                                                                                                  \
            for (int c = 0; c < copies; c++)                                                                   \
                y[(size_t)c * ystride + r] = (acc0[c] + acc1[c]) + (acc2[c] + acc3[c]);                        \
        }                                                                                                      \
    }

static void csr_lanes_baseline(const csr *a, int rows, const double *restrict xt, int copies,
                               double *restrict y, size_t ystride) CSR_LANES_BODY

#if BEAR_AVX2
/* compiled for AVX2 as `columns_avx2` is, chosen at run time */
__attribute__((target("avx2"))) static void csr_lanes_avx2(const csr *a, int rows, const double *restrict xt,
                                                           int copies, double *restrict y,
                                                           size_t ystride) CSR_LANES_BODY
#endif

/* y[c * ystride + r] = row r of a times copy c of x (x[c * xstride], cols entries), r < rows, c < copies (<=
 * BLOCK): csr_row's numbers, each entry loaded once for all copies. */
static void csr_copies(bear_model *md, const csr *a, int rows, int cols, const double *x, size_t xstride,
                       int copies, double *y, size_t ystride)
{
    if (copies == 1) {
        for (int i = 0; i < rows; i++)
            y[a->order[i]] = csr_row(a, a->order[i], x);
        return;
    }
    double *xt = md->lanes;
    for (int j = 0; j < cols; j++) {
        double *lane = xt + (size_t)j * BLOCK;
        for (int c = 0; c < copies; c++)
            lane[c] = x[(size_t)c * xstride + j];
        for (int c = copies; c < BLOCK; c++)
            lane[c] = 0.0;
    }
    CHOSEN(csr_lanes)(a, rows, xt, copies, y, ystride);
}

static int open_envelope(bear_model *md)
{
    int bad = 0, m = md->m, size = md->size;
    const int32_t *flags = required(md, "flags", 1, 4, 1, &bad);
    if (bad)
        return 1;
    md->has_sun = flags[0], md->has_solar = flags[1], md->has_sched = flags[2], md->shared_hours = flags[3];
    md->n_sun = md->len[BEAR_BLOCK_SUN];
    if (md->has_solar) {
        long rows = entry_rows(md, "sun_h");
        md->solar_hours = (int)(rows / 4);
        md->sun_h = required(md, "sun_h", 0, 4L * md->solar_hours, md->n_sun, &bad);
        if (!bad && md->solar_hours < 1)
            return fail(md, "data block: no solar hours");
    }
    md->n_c = md->len[BEAR_BLOCK_FILMS];
    md->n_r = md->len[BEAR_BLOCK_LINKS];
    const int32_t *n_in = required(md, "film_n_in", 1, 1, 1, &bad);
    const int32_t *prefix = required(md, "face_prefix", 1, 1, 1, &bad);
    if (bad)
        return 1;
    md->n_in = n_in[0];
    md->prefix = prefix[0];
    md->n_rows = (int)entry_rows(md, "face_indptr") - 1;
    md->n_stars = md->n_rows - md->n_c;
    if (md->n_in < 0 || md->n_in > md->n_c || md->n_r != md->n_in || md->prefix < 0 || md->prefix > size
        || md->n_stars < 0 || (md->n_in > 0 && md->n_stars != m))
        return fail(md, "data block: inconsistent films (%d faces, %d inside, %d links, %d stars)", md->n_c,
                    md->n_in, md->n_r, md->n_stars);
    if (open_csr(md, "face", "face", md->n_rows, md->prefix, &md->face))
        return 1;
    md->films_air = required(md, "films_air", 1, md->n_in, 1, &bad);
    md->film_area = required(md, "film_area", 0, md->n_c, 1, &bad);
    md->film_nominal = required(md, "film_nominal", 0, md->n_c, 1, &bad);
    md->film_g = required(md, "film_g", 0, md->n_c, 1, &bad);
    md->walton = required(md, "walton", 0, 3, md->n_c, &bad);
    md->link_area = required(md, "link_area", 0, md->n_r, 1, &bad);
    md->link_eps = required(md, "link_eps", 0, md->n_r, 1, &bad);
    md->link_hr = required(md, "link_hr", 0, md->n_r, 1, &bad);
    md->star_g = required(md, "star_g", 0, md->n_stars, 1, &bad);
    md->g_air = required(md, "g_air", 0, m, 1, &bad);
    if (bad || open_csr(md, "H", "air balance", m, size, &md->H))
        return 1;
    for (int i = 0; i < md->n_in; i++)
        if (md->films_air[i] < 0 || md->films_air[i] >= m)
            return fail(md, "data block: face %d faces zone %d of %d", i, md->films_air[i], m);
    int n_out = md->n_c - md->n_in;
    if (md->has_sched) {
        md->n_hours = (int)entry_rows(md, "gains_h");
        if (md->n_hours < 1)
            return fail(md, "data block lacks entry 'gains_h'");
        int h = md->n_hours;
        md->gains_h = required(md, "gains_h", 0, h, 3L * m, &bad);
        md->occupants_h = required(md, "occupants_h", 0, h, m, &bad);
        md->activity_h = required(md, "activity_h", 0, h, m, &bad);
        md->people_poly = required(md, "people_poly", 0, h, 3L * m, &bad);
        md->f_rad = required(md, "f_rad", 0, m, 1, &bad);
        md->sky_h = required(md, "sky_h", 0, h, 1, &bad);
        md->dg_h = required(md, "dg_h", 0, h, m, &bad);
        if (n_out > 0) {
            md->film_eps = required(md, "film_eps", 0, n_out, 1, &bad);
            md->film_hr = required(md, "film_hr", 0, n_out, 1, &bad);
            md->forced = required(md, "forced", 0, h, n_out, &bad);
        }
        md->n_vent = (int)entry_rows(md, "vent_zone");
        if (md->n_vent > 0) {
            md->vent_zone = required(md, "vent_zone", 1, md->n_vent, 1, &bad);
            md->vent_limits = required(md, "vent_limits", 0, 5, md->n_vent, &bad);
            md->vent_g = required(md, "vent_g", 0, h, md->n_vent, &bad);
            md->vent_discharge = required(md, "vent_discharge", 0, md->n_vent, 1, &bad);
            md->vent_stack = entry(md, "vent_stack", 0, h, md->n_vent, &bad);
            if (!bad)
                for (int v = 0; v < md->n_vent; v++)
                    if (md->vent_zone[v] < 0 || md->vent_zone[v] >= m)
                        return fail(md, "data block: ventilation %d in zone %d of %d", v, md->vent_zone[v], m);
        } else {
            md->n_vent = 0;
        }
        if (bad)
            return 1;
        if (md->shared_hours && md->solar_hours != md->n_hours)
            return fail(md, "data block: shared hours of unequal length");
        md->occupied = malloc((size_t)h);
        md->f_conv = alloc((size_t)m, &bad);
        if (md->occupied == NULL || bad)
            return fail(md, "out of memory");
        for (int k = 0; k < h; k++) {
            md->occupied[k] = 0;
            for (int i = 0; i < m; i++)
                if (md->occupants_h[(size_t)k * m + i] != 0.0)
                    md->occupied[k] = 1;
        }
        for (int i = 0; i < m; i++)
            md->f_conv[i] = 1.0 - md->f_rad[i];
    } else if (n_out > 0) {
        return fail(md, "data block: exterior films need the schedules' wind");
    }
    md->t_nodes = alloc((size_t)BLOCK * md->n_rows, &bad);
    md->s = alloc((size_t)md->n_c, &bad);
    md->root = alloc((size_t)md->n_c, &bad);
    md->across = alloc((size_t)md->n_c, &bad);
    return bad ? fail(md, "out of memory") : 0;
}

bear_model *bear_open(const void *block, size_t size, char *error, size_t error_size)
{
    bear_model *md = calloc(1, sizeof *md);
    if (md == NULL) {
        if (error && error_size)
            snprintf(error, error_size, "out of memory");
        return NULL;
    }
    md->block = block;
    md->block_size = size;
    int bad = 0;
    if (block == NULL || size < HEAD_BYTES || memcmp(block, "BEARBLK", 7) != 0) {
        bad = fail(md, "not a bear-fmu data block");
    } else if ((uintptr_t)block % 8 != 0) {
        bad = fail(md, "the data block must start at an 8-byte boundary");
    } else if (read_u32(md->block + 8) != BEAR_BLOCK_VERSION) {
        bad = fail(md, "data block version %u, this step reads version %d", read_u32(md->block + 8),
                   BEAR_BLOCK_VERSION);
    } else {
        md->count = (int)read_u32(md->block + 12);
        if ((size - HEAD_BYTES) / ENTRY_BYTES < (size_t)md->count)
            bad = fail(md, "data block truncated (%d entries)", md->count);
    }
    const int32_t *dims = bad ? NULL : required(md, "dims", 1, 5, 1, &bad);
    const int32_t *layout = bad ? NULL : required(md, "layout", 1, BEAR_N_BLOCKS, 2, &bad);
    if (!bad) {
        md->n = dims[0], md->m = dims[1], md->size = dims[2], md->physics = dims[3], md->n_held = dims[4];
        int at = 0;
        for (int b = 0; b < BEAR_N_BLOCKS; b++) {
            md->off[b] = layout[2 * b], md->len[b] = layout[2 * b + 1];
            if (md->off[b] != at || md->len[b] < 0)
                bad = fail(md, "data block: step vector block %d out of order", b);
            at += md->len[b];
        }
        if (!bad && (md->n < 1 || md->m < 1 || md->m > md->n || at != md->size || md->len[BEAR_BLOCK_STATE] != md->n
                     || md->len[BEAR_BLOCK_AIR] != md->m || md->len[BEAR_BLOCK_WEATHER] != 3
                     || md->len[BEAR_BLOCK_OCCUPANTS] != 1 || md->physics < BEAR_CLASSIC
                     || md->physics > BEAR_ENVELOPE || md->n_held < 0))
            bad = fail(md, "data block: inconsistent sizes (n %d, m %d, size %d)", md->n, md->m, md->size);
    }
    if (!bad) {
        int n = md->n, m = md->m, cols = n + 4;
        md->wide = 2 * n + 4;
        md->tail = md->size - n - 4;
        md->full_occ = required(md, "full_occ", 0, m, 1, &bad);
        md->spread = required(md, "spread", 0, n, m, &bad);
        if (md->n_held > 0) {
            md->held_dt = required(md, "held_dt", 0, md->n_held, 1, &bad);
            md->held_Phi = required(md, "held_Phi", 0, (long)md->n_held * n, n, &bad);
        }
        if (!bad)
            bad = open_csr(md, "heat", "heat map", n, md->tail, &md->heat);
        if (!bad)
            bad = open_csr(md, "D", "derivative", n, md->wide, &md->D);
        md->lam = entry(md, "modal_lambda", 0, n, 1, &bad);
        if (md->lam != NULL) {
            md->V = required(md, "modal_V", 0, n, n, &bad);
            md->Vinv = required(md, "modal_Vinv", 0, n, n, &bad);
            md->Q = required(md, "modal_Q", 0, n, cols, &bad);
        }
        md->envelope = md->physics == BEAR_ENVELOPE;
        if (!bad && md->envelope)
            bad = open_envelope(md);
        else if (!bad && md->size != n + 4 + m)
            bad = fail(md, "data block: a %s step vector has %d entries, not %d",
                       md->physics == BEAR_CLASSIC ? "classic" : "paper", md->size, n + 4 + m);
    }
    if (!bad) {
        int n = md->n, cols = n + 4;
        if (md->n_held > 0 && (md->held_PhiT = alloc((size_t)md->n_held * n * n, &bad)) != NULL)
            for (int h = 0; h < md->n_held; h++)
                transpose(md->held_Phi + (size_t)h * n * n, md->held_PhiT + (size_t)h * n * n, n, n);
        if (md->lam != NULL) {
            if ((md->Vinv_T = alloc((size_t)n * n, &bad)) != NULL)
                transpose(md->Vinv, md->Vinv_T, n, n);
            if ((md->V_T = alloc((size_t)n * n, &bad)) != NULL)
                transpose(md->V, md->V_T, n, n);
            if ((md->Q_T = alloc((size_t)n * cols, &bad)) != NULL)
                transpose(md->Q, md->Q_T, n, cols);
        }
        md->z = alloc((size_t)BLOCK * md->size, &bad);
        int lanes = md->wide > md->tail ? md->wide : md->tail;
        md->lanes = alloc((size_t)BLOCK * (lanes > md->prefix ? lanes : md->prefix), &bad);
        md->z_end = alloc((size_t)md->size, &bad);
        md->zc_end = alloc((size_t)md->wide, &bad);
        md->x_held = alloc((size_t)md->n, &bad);
        md->x_end = alloc((size_t)md->n, &bad);
        md->zc = alloc((size_t)BLOCK * md->wide, &bad);
        md->zone_a = alloc((size_t)md->m, &bad);
        md->zone_b = alloc((size_t)md->m, &bad);
        md->zone_c = alloc((size_t)md->m, &bad);
        md->airflow = alloc((size_t)BLOCK * md->m, &bad);
        md->y1 = alloc((size_t)BLOCK * md->n, &bad);
        md->y2 = alloc((size_t)BLOCK * md->n, &bad);
        md->y3 = alloc((size_t)BLOCK * md->n, &bad);
        if (bad)
            fail(md, "out of memory");
    }
    if (bad) {
        if (error && error_size)
            snprintf(error, error_size, "%s", md->error);
        bear_close(md);
        return NULL;
    }
    return md;
}

static void band_release(band_work *w)
{
    free(w->b_t);
    free(w->a);
    free(w->rhs);
    free(w->target);
    free(w->more);
    free(w->d_air);
    free(w->d_film);
    free(w->free_t);
    free(w->idx);
    free(w->zone_films);
    free(w->zone_first);
    free(w->on);
    memset(w, 0, sizeof *w);
}

void bear_close(bear_model *md)
{
    if (md == NULL)
        return;
    band_release(&md->band);
    for (int i = 0; i < MODAL_CACHE; i++)
        free(md->modal_cache[i].a);
    for (int i = 0; i < PADE_CACHE; i++) {
        free(md->pade_cache[i].a);
        free(md->ramp_cache[i].a);
    }
    free(md->face.order);
    free(md->H.order);
    free(md->heat.order);
    free(md->D.order);
    free(md->occupied);
    free(md->f_conv);
    free(md->t_nodes);
    free(md->s);
    free(md->root);
    free(md->across);
    free(md->z);
    free(md->lanes);
    free(md->z_end);
    free(md->zc_end);
    free(md->x_held);
    free(md->x_end);
    free(md->zc);
    free(md->zone_a);
    free(md->zone_b);
    free(md->zone_c);
    free(md->airflow);
    free(md->y1);
    free(md->y2);
    free(md->y3);
    free(md->held_PhiT);
    free(md->Vinv_T);
    free(md->V_T);
    free(md->Q_T);
    free(md);
}

const char *bear_error(const bear_model *md) { return md ? md->error : "no model"; }
int bear_n_states(const bear_model *md) { return md->n; }
int bear_n_zones(const bear_model *md) { return md->m; }
int bear_size(const bear_model *md) { return md->size; }
int bear_physics(const bear_model *md) { return md->physics; }
const double *bear_spread(const bear_model *md) { return md->spread; }

#if defined(__VERSION__)
#define BEAR_COMPILER __VERSION__
#else
#define BEAR_COMPILER "an unnamed compiler"
#endif
#if defined(__OPTIMIZE__)
#define BEAR_OPTIMISED "optimised"
#else
#define BEAR_OPTIMISED "not optimised"
#endif
#if BEAR_AVX2 && !defined(__AVX2__)
#define BEAR_DISPATCH ", AVX2 where the processor has it"
#else
#define BEAR_DISPATCH ""
#endif
#if defined(__AVX512F__)
#define BEAR_ISA "AVX-512"
#elif defined(__AVX2__)
#define BEAR_ISA "AVX2"
#elif defined(__AVX__)
#define BEAR_ISA "AVX"
#elif defined(__SSE2__) || defined(_M_X64)
#define BEAR_ISA "SSE2 (the x86-64 baseline)"
#else
#define BEAR_ISA "no x86 vector instructions"
#endif

const char *bear_build_info(void)
{
    return "compiler " BEAR_COMPILER ", " BEAR_OPTIMISED ", " BEAR_ISA BEAR_DISPATCH;
}

static double sensible_heat_nonlinear(double m, double t)
{
    return C1 + C2 * m + C3 * m * m + t * (C5 * m + C6 * m * m) + t * t * (C7 + C8 * m + C9 * m * m);
}

double bear_sensible_heat(double activity, double t) { return sensible_heat_nonlinear(activity, t) + C4 * t; }
double bear_sensible_heat_nonlinear(double activity, double t) { return sensible_heat_nonlinear(activity, t); }

/* gains._hour: the row of an n-hour series repeating over the years that holds t s, and the share of it gone
 * (Python's float modulo, which takes the divisor's sign). */
static int hour_of(double t, int n, double *share)
{
    double h = fmod(t / HOUR_S, (double)n);
    if (h != 0.0 && h < 0.0)
        h += (double)n;
    long k = (long)h;
    *share = h - (double)k;
    return (int)(k % n);
}

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* gains._radiant_heat: the inside long-wave links' corrections from the faces' and stars' temperatures. */
static void radiant_heat(bear_model *md, double *z, const double *t_nodes)
{
    const double *star0 = t_nodes + md->n_c;
    double *num = md->zone_a, *den = md->zone_b, *s = md->s;
    for (int a = 0; a < md->m; a++)
        num[a] = den[a] = 0.0;
    for (int i = 0; i < md->n_in; i++) {
        int a = md->films_air[i];
        double f_k = clip(t_nodes[i], RADIANT_LO, RADIANT_HI) + KELVIN;
        double s_k = clip(star0[a], RADIANT_LO, RADIANT_HI) + KELVIN;
        double dg = md->link_area[i] * (md->link_eps[i] * (f_k * f_k + s_k * s_k) * (f_k + s_k) - md->link_hr[i]);
        s[i] = dg * md->film_g[i] / (md->film_g[i] + dg);
        num[a] += s[i] * t_nodes[i];
        den[a] += s[i];
    }
    for (int a = 0; a < md->m && md->n_in > 0; a++)
        num[a] = (md->star_g[a] * star0[a] + num[a]) / (md->star_g[a] + den[a]);
    double *links = z + md->off[BEAR_BLOCK_LINKS];
    for (int i = 0; i < md->n_in; i++)
        links[i] = s[i] * (num[md->films_air[i]] - t_nodes[i]);
}

/* Each face's film conductance change s (W/K) at the hour k (-1: no schedules) from its temperature difference
 * d = t_face - across (K, into s on entry), for the n_c faces, inside ones first (gains._film_heat). The cube root
 * |d|^(1/3), to 1e-15 of libm's cbrt (np.cbrt's) in a fraction of its time: a guess from the high word's bits (a
 * third of them: the multiply-shift is the division by 3 of a 32-bit word, which vectorises), two Halley
 * iterations y (y^3 + 2a) / (2 y^3 + a), whose error cubes (3 % -> 1e-5 -> 1e-14), and a Newton step for the last
 * bits; zero, the extremes, infinite and NaN go to cbrt. No branch but the rare one to cbrt, so that the faces'
 * loops vectorise. */
#define FILM_BODY                                                                                              \
    {                                                                                                          \
        int n_c = md->n_c, n_in = md->n_in, n_out = n_c - n_in;                                                \
        const double *sign = md->walton, *unstable = md->walton + n_c, *stable = md->walton + 2 * n_c;         \
        const double *area = md->film_area, *nominal = md->film_nominal, *g = md->film_g;                      \
        for (int j = 0; j < n_c; j++) {                                                                        \
            double v = s[j], y;                                                                                \
            pun p;                                                                                             \
            p.d = fabs(v);                                                                                     \
            double a = p.d;                                                                                    \
            p.u = (((p.u >> 32) * UINT64_C(0xAAAAAAAB) >> 33) + UINT64_C(715094163)) << 32;                   \
            y = p.d;                                                                                           \
            for (int i = 0; i < 2; i++) {                                                                      \
                double y3 = y * y * y;                                                                         \
                y *= (y3 + 2.0 * a) / (2.0 * y3 + a);                                                          \
            }                                                                                                  \
            y -= (y - a / (y * y)) / 3.0;                                                                      \
            root[j] = v < 0.0 ? -y : y;                                                                        \
        }                                                                                                      \
        for (int j = 0; j < n_c; j++) {                                                                        \
            double a = fabs(s[j]);                                                                             \
            if (!(a >= 1e-300 && a <= 1e300)) /* where y^3 and 2 y^3 + a stay normal */                        \
                root[j] = cbrt(s[j]);                                                                          \
        }                                                                                                      \
        for (int j = 0; j < n_c; j++) {                                                                        \
            double a = root[j], h = a * sign[j] > 0.0 ? unstable[j] : stable[j];                               \
            h *= fabs(a);                                                                                      \
            s[j] = h < H_CONV_MIN ? H_CONV_MIN : h;                                                            \
        }                                                                                                      \
        if (md->forced != NULL)                                                                                \
            for (int o = 0; o < n_out; o++) {                                                                  \
                double t_k = t_face[n_in + o] + KELVIN, a_k = across[n_in + o] + KELVIN;                       \
                s[n_in + o] += md->forced[(size_t)k * n_out + o]                                               \
                               + md->film_eps[o] * (t_k * t_k + a_k * a_k) * (t_k + a_k) - md->film_hr[o];     \
            }                                                                                                  \
        for (int j = 0; j < n_c; j++) {                                                                        \
            double dg = area[j] * (s[j] - nominal[j]);                                                         \
            s[j] = dg * g[j] / (g[j] + dg); /* dg / (1 + dg / G_f), one division */                            \
        }                                                                                                      \
    }

typedef union {
    double d;
    uint64_t u;
} pun;

static void film_conductances_baseline(const bear_model *md, int k, const double *restrict t_face,
                                       const double *restrict across, double *restrict root,
                                       double *restrict s) FILM_BODY

#if BEAR_AVX2
__attribute__((target("avx2"))) static void film_conductances_avx2(const bear_model *md, int k,
                                                                   const double *restrict t_face,
                                                                   const double *restrict across,
                                                                   double *restrict root,
                                                                   double *restrict s) FILM_BODY
#endif

static void film_conductances(bear_model *md, int k, const double *t_face, const double *across, double *s)
{
    CHOSEN(film_conductances)(md, k, t_face, across, md->root, s);
}

/* gains._film_heat: each face's film correction at the hour k (-1: no schedules), the zones' airflow beyond the
 * matrix's (W/K, NULL: none) settling with their inside films, from the faces' and stars' temperatures t_nodes
 * (the face rows times z). */
static void film_heat(bear_model *md, double *z, int k, const double *airflow, const double *t_nodes)
{
    radiant_heat(md, z, t_nodes);
    const double *t_face = t_nodes;
    double t_out = z[md->off[BEAR_BLOCK_WEATHER]], *across = md->across, *s = md->s;
    int n_in = md->n_in;
    for (int j = 0; j < md->n_c; j++) {
        across[j] = j < n_in ? z[md->films_air[j]] : t_out;
        s[j] = t_face[j] - across[j];
    }
    film_conductances(md, k, t_face, across, s);
    double *films = z + md->off[BEAR_BLOCK_FILMS];
    if (n_in > 0) {
        /* the air settles from its own balance T_0, before any film's correction (gains.py) */
        double *total = md->zone_a, *num = md->zone_b, *t_air = md->zone_c;
        for (int j = 0; j < md->n_c; j++)
            films[j] = 0.0;
        csr_copies(md, &md->H, md->m, md->size, z, (size_t)md->size, 1, t_air, (size_t)md->m);
        for (int a = 0; a < md->m; a++) {
            double flow = airflow ? airflow[a] : 0.0;
            total[a] = flow;
            num[a] = md->g_air[a] * t_air[a] + flow * t_out;
        }
        for (int i = 0; i < n_in; i++) { /* only the films adding conductance settle with the air */
            double settle = s[i] > 0.0 ? s[i] : 0.0;
            total[md->films_air[i]] += settle;
            num[md->films_air[i]] += settle * t_face[i];
        }
        for (int a = 0; a < md->m; a++)
            t_air[a] = num[a] / (md->g_air[a] + total[a]);
        for (int i = 0; i < n_in; i++)
            across[i] = t_air[md->films_air[i]];
    }
    for (int j = 0; j < md->n_c; j++)
        films[j] = s[j] * (across[j] - t_face[j]);
}

/* gains._people_in_hour: the scheduled occupants' sensible heat per zone in hour k at zone air t_air (degC). */
static void people_in_hour(const bear_model *md, int k, const double *t_air, double *heat)
{
    int m = md->m;
    const double *poly = md->people_poly + (size_t)k * 3 * m;
    for (int a = 0; a < m; a++) {
        double sens = poly[2 * m + a] * t_air[a];
        sens += poly[m + a];
        sens *= t_air[a];
        sens += poly[a];
        sens = sens < 0.0 ? 0.0 : sens;
        double act = md->activity_h[(size_t)k * m + a];
        sens = sens > act ? act : sens;
        heat[a] = sens * md->occupants_h[(size_t)k * m + a];
    }
}

int bear_people_heat(bear_model *md, double t, const double *t_air, double *heat)
{
    md->error[0] = '\0';
    if (!md->envelope || !md->has_sched) {
        for (int a = 0; a < md->m; a++)
            heat[a] = 0.0;
        return 0;
    }
    double f;
    people_in_hour(md, hour_of(t, md->n_hours, &f), t_air, heat);
    return 0;
}

/* gains.EnvelopeGains.fill up to the films: the sources and, with schedules, the hour *k (0 on entry) and the
 * zones' airflow beyond the matrix's dg (m, W/K); z's state, weather and air heat being set. */
static int fill_sources(bear_model *md, double *z, double t, double dni, double dhi, int internal_gains, int people,
                        double later, int *k, double *dg)
{
    int m = md->m, w = md->off[BEAR_BLOCK_WEATHER];
    if (md->has_sun) {
        double ghi = z[w + 2];
        if (!md->has_solar) {
            if (dni != 0.0 || dhi != 0.0 || ghi != 0.0)
                return fail(md, "this building has sunlit surfaces but no solar geometry; it cannot take "
                                "irradiance");
        } else {
            double f;
            int i = hour_of(t, md->solar_hours, &f);
            f = f + later / HOUR_S; /* a hold's end: the sun later, t's hour's rows */
            const double *rows = md->sun_h + (size_t)i * 4 * md->n_sun;
            double *sun = z + md->off[BEAR_BLOCK_SUN], dni_f = dni * f;
            for (int c = 0; c < md->n_sun; c++)
                sun[c] = dni * rows[c] + dni_f * rows[md->n_sun + c] + dhi * rows[2 * md->n_sun + c]
                         + ghi * rows[3 * md->n_sun + c];
            *k = i;
        }
    }
    if (!md->has_sched)
        return 0;
    if (!(md->shared_hours && md->has_solar)) {
        double f;
        *k = hour_of(t, md->n_hours, &f);
    }
    int h = *k;
    double t_out = z[w], *conv = z + md->off[BEAR_BLOCK_CONVECTIVE], *rad = z + md->off[BEAR_BLOCK_RADIANT];
    double *internal = conv; /* convective, radiant and short-wave blocks are contiguous */
    for (int c = 0; c < 3 * m; c++)
        internal[c] = internal_gains ? md->gains_h[(size_t)h * 3 * m + c] : 0.0;
    if (people && md->occupied[h]) {
        people_in_hour(md, h, z, md->zone_a);
        for (int a = 0; a < m; a++) {
            conv[a] += md->f_conv[a] * md->zone_a[a];
            rad[a] += md->f_rad[a] * md->zone_a[a];
        }
    }
    z[md->off[BEAR_BLOCK_SKY]] = md->sky_h[h];
    for (int a = 0; a < m; a++)
        dg[a] = md->dg_h[(size_t)h * m + a];
    if (md->n_vent > 0) {
        const double *lim = md->vent_limits;
        int nv = md->n_vent;
        for (int v = 0; v < nv; v++) {
            double t_v = z[md->vent_zone[v]];
            int runs = lim[v] <= t_v && t_v <= lim[nv + v] && lim[2 * nv + v] <= t_out && t_out <= lim[3 * nv + v]
                       && t_v - t_out >= lim[4 * nv + v];
            double g = md->vent_g[(size_t)h * nv + v];
            if (md->vent_stack != NULL) {
                double dt = fabs(t_v - t_out);
                double c_d = isnan(md->vent_discharge[v]) ? 0.40 + 0.0045 * dt : md->vent_discharge[v];
                /* sqrt(a^2 + b^2), not hypot: libm's hypot would ask for a glibc of 2022 (2.35) */
                double stack = c_d * md->vent_stack[(size_t)h * nv + v] * sqrt(dt / (t_v + KELVIN));
                g = sqrt(g * g + stack * stack);
            }
            dg[md->vent_zone[v]] += runs ? g : 0.0;
        }
    }
    return 0;
}

/* gains.EnvelopeGains.fill from the films on: films, long-wave links and the airflow term, from fill_sources's
 * hour k and airflow dg and the faces' and stars' temperatures t_nodes. */
static void fill_films(bear_model *md, double *z, int k, const double *dg, const double *t_nodes)
{
    if (!md->has_sched) {
        film_heat(md, z, -1, NULL, t_nodes);
        return;
    }
    int m = md->m;
    double t_out = z[md->off[BEAR_BLOCK_WEATHER]], *air = z + md->off[BEAR_BLOCK_AIR], *share = md->zone_a;
    film_heat(md, z, k, dg, t_nodes);
    for (int a = 0; a < m; a++)
        share[a] = dg[a] * md->g_air[a] / (md->g_air[a] + dg[a]);
    /* The air nodes' own balance without the extra airflow gives T_0 (gains.py's module docstring). */
    double *t0 = md->zone_c;
    csr_copies(md, &md->H, m, md->size, z, (size_t)md->size, 1, t0, (size_t)m);
    for (int a = 0; a < m; a++)
        md->zone_c[a] = share[a] * (t_out - t0[a]);
    for (int a = 0; a < m; a++)
        air[a] += md->zone_c[a];
}

/* step.Step.vector up to the faces' temperatures (which read z up to the sources): state, weather, air heat and
 * the envelope's sources; *k and dg (m) for vector_end. */
static int vector_begin(bear_model *md, double *z, double t, const double *x, double t_out, double t_ground,
                        double ghi, double dni, double dhi, const double *q_air, int internal_gains, int people,
                        double later, int *k, double *dg)
{
    int n = md->n, m = md->m, w = md->off[BEAR_BLOCK_WEATHER];
    double *air = z + md->off[BEAR_BLOCK_AIR];
    memcpy(z, x, (size_t)n * sizeof *z);
    z[w] = t_out;
    z[w + 1] = t_ground;
    z[w + 2] = ghi;
    z[md->off[BEAR_BLOCK_OCCUPANTS]] = 0.0; /* read (times zero) by the airflow balance before it is set below */
    for (int a = 0; a < m; a++)
        air[a] = q_air ? q_air[a] : 0.0;
    *k = 0;
    return md->envelope && fill_sources(md, z, t, dni, dhi, internal_gains, people, later, k, dg);
}

/* The faces' and radiant stars' temperatures t_nodes (copies x n_rows) of `copies` (<= BLOCK) vectors z (copies
 * x size). */
static void faces(bear_model *md, const double *z, int copies, double *t_nodes)
{
    csr_copies(md, &md->face, md->n_rows, md->prefix, z, (size_t)md->size, copies, t_nodes, (size_t)md->n_rows);
}

/* step.Step.vector from the films on: the envelope's films and airflow, then the occupants' heat. */
static void vector_end(bear_model *md, double *z, int k, const double *dg, const double *t_nodes, double activity,
                       const double *occupants)
{
    int m = md->m, o = md->off[BEAR_BLOCK_OCCUPANTS];
    double *air = z + md->off[BEAR_BLOCK_AIR];
    if (md->envelope)
        fill_films(md, z, k, dg, t_nodes);
    double sum = 0.0;
    for (int a = 0; a < m; a++)
        sum += z[a];
    double t_mean = sum * (1.0 / m);
    double q_nl = sensible_heat_nonlinear(activity, t_mean);
    if (occupants == NULL) {
        z[o] = q_nl;
    } else {
        z[o] = 0.0;
        double linear = C4 * t_mean;
        for (int a = 0; a < m; a++) {
            air[a] += (occupants[a] - md->full_occ[a]) * linear;
            air[a] += occupants[a] * q_nl;
        }
    }
}

/* step.Step.vector: the step vector of one building into z. */
static int vector(bear_model *md, double *z, double t, const double *x, double t_out, double t_ground, double ghi,
                  double dni, double dhi, const double *q_air, double activity, const double *occupants,
                  int internal_gains, int people, double later)
{
    int k;
    if (vector_begin(md, z, t, x, t_out, t_ground, ghi, dni, dhi, q_air, internal_gains, people, later, &k,
                     md->airflow))
        return 1;
    if (md->envelope)
        faces(md, z, 1, md->t_nodes);
    vector_end(md, z, k, md->airflow, md->t_nodes, activity, occupants);
    return 0;
}

/* ------------------------------------------------------------------------------------ discretisation */

/* The index of the held discretisation of a step of dt s, or -1. */
static int held_index(const bear_model *md, double dt)
{
    for (int i = 0; i < md->n_held; i++)
        if (md->held_dt[i] == dt)
            return i;
    return -1;
}

static cached *lookup(bear_model *md, cached *cache, int count, double dt, size_t doubles, int *fresh)
{
    cached *slot = NULL;
    *fresh = 0;
    md->clock++;
    for (int i = 0; i < count; i++) {
        if (cache[i].a != NULL && cache[i].dt == dt) {
            cache[i].used = md->clock;
            return &cache[i];
        }
        if (slot == NULL || cache[i].a == NULL || (slot->a != NULL && cache[i].used < slot->used))
            slot = &cache[i];
    }
    if (slot->a == NULL && (slot->a = malloc(doubles * sizeof(double))) == NULL)
        return NULL;
    slot->dt = dt;
    slot->used = md->clock;
    *fresh = 1;
    return slot;
}

/* The ramp's factor (exp(x) - 1 - x) / (x^2 / dt) of x = lambda dt (dt / 2 where lambda = 0), as
 * discretize.ramp_phi has it. */
static double ramp_phi(double l, double dt)
{
    double x = l * dt;
    if (fabs(x) < RAMP_SERIES)
        return dt * (0.5 + x * (1.0 / 6 + x * (1.0 / 24 + x * (1.0 / 120 + x * (1.0 / 720 + x / 5040)))));
    return dt * ((expm1(x) - x) / (x * x));
}

/* exp(lambda dt), phi1 = (exp(lambda dt) - 1) / lambda (dt where lambda = 0), as discretize.phi, and the ramp's
 * factor. */
static const double *modal_factors(bear_model *md, double dt)
{
    int fresh, n = md->n;
    cached *c = lookup(md, md->modal_cache, MODAL_CACHE, dt, 3 * (size_t)n, &fresh);
    if (c == NULL) {
        fail(md, "out of memory");
        return NULL;
    }
    if (fresh)
        for (int k = 0; k < n; k++) {
            double l = md->lam[k];
            c->a[k] = exp(l * dt);
            c->a[n + k] = l == 0.0 ? dt : expm1(l * dt) / l;
            c->a[2 * n + k] = ramp_phi(l, dt);
        }
    return c->a;
}

/* c (r x q) = a (r x p) b (p x q), row-major. */
static void matmul(const double *a, const double *b, double *c, int r, int p, int q)
{
    for (int i = 0; i < r; i++) {
        double *ci = c + (size_t)i * q;
        for (int j = 0; j < q; j++)
            ci[j] = 0.0;
        for (int k = 0; k < p; k++) {
            double aik = a[(size_t)i * p + k];
            const double *bk = b + (size_t)k * q;
            for (int j = 0; j < q; j++)
                ci[j] += aik * bk[j];
        }
    }
}

/* Solves a x = b for q right-hand sides by LU with partial pivoting; a and b (p x p, p x q) are overwritten. */
static int solve(double *a, double *b, int p, int q)
{
    for (int col = 0; col < p; col++) {
        int piv = col;
        for (int r = col + 1; r < p; r++)
            if (fabs(a[(size_t)r * p + col]) > fabs(a[(size_t)piv * p + col]))
                piv = r;
        if (a[(size_t)piv * p + col] == 0.0)
            return 1;
        if (piv != col) {
            for (int j = 0; j < p; j++) {
                double tmp = a[(size_t)col * p + j];
                a[(size_t)col * p + j] = a[(size_t)piv * p + j];
                a[(size_t)piv * p + j] = tmp;
            }
            for (int j = 0; j < q; j++) {
                double tmp = b[(size_t)col * q + j];
                b[(size_t)col * q + j] = b[(size_t)piv * q + j];
                b[(size_t)piv * q + j] = tmp;
            }
        }
        for (int r = col + 1; r < p; r++) {
            double f = a[(size_t)r * p + col] / a[(size_t)col * p + col];
            if (f == 0.0)
                continue;
            for (int j = col; j < p; j++)
                a[(size_t)r * p + j] -= f * a[(size_t)col * p + j];
            for (int j = 0; j < q; j++)
                b[(size_t)r * q + j] -= f * b[(size_t)col * q + j];
        }
    }
    for (int col = p - 1; col >= 0; col--) {
        double d = a[(size_t)col * p + col];
        for (int j = 0; j < q; j++) {
            double v = b[(size_t)col * q + j];
            for (int k = col + 1; k < p; k++)
                v -= a[(size_t)col * p + k] * b[(size_t)k * q + j];
            b[(size_t)col * q + j] = v / d;
        }
    }
    return 0;
}

/* expm(s) of a p x p matrix in place: Higham's scaling and squaring with the degree-13 Pade approximant. */
static int expm(double *s, int p)
{
    static const double b[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                 1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
    size_t pp = (size_t)p * p;
    double *w = malloc(7 * pp * sizeof(double));
    if (w == NULL)
        return 1;
    double *a2 = w, *a4 = w + pp, *a6 = w + 2 * pp, *u = w + 3 * pp, *v = w + 4 * pp, *t1 = w + 5 * pp,
           *t2 = w + 6 * pp;
    double norm = 0.0;
    for (int j = 0; j < p; j++) {
        double col = 0.0;
        for (int i = 0; i < p; i++)
            col += fabs(s[(size_t)i * p + j]);
        norm = col > norm ? col : norm;
    }
    int squarings = 0;
    if (norm > 5.371920351148152) {
        squarings = (int)ceil(log2(norm / 5.371920351148152));
        double scale = ldexp(1.0, -squarings);
        for (size_t i = 0; i < pp; i++)
            s[i] *= scale;
    }
    matmul(s, s, a2, p, p, p);
    matmul(a2, a2, a4, p, p, p);
    matmul(a4, a2, a6, p, p, p);
    for (size_t i = 0; i < pp; i++) {
        t1[i] = b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i];
        t2[i] = b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i];
    }
    matmul(a6, t1, u, p, p, p);
    matmul(a6, t2, v, p, p, p);
    for (size_t i = 0; i < pp; i++) {
        u[i] += b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i];
        v[i] += b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i];
    }
    for (int i = 0; i < p; i++) {
        u[(size_t)i * p + i] += b[1];
        v[(size_t)i * p + i] += b[0];
    }
    matmul(s, u, t1, p, p, p); /* U = A (...) */
    for (size_t i = 0; i < pp; i++) {
        t2[i] = v[i] - t1[i]; /* V - U */
        s[i] = v[i] + t1[i];  /* V + U */
    }
    int status = solve(t2, s, p, p);
    for (int k = 0; k < squarings && !status; k++) {
        matmul(s, s, t1, p, p, p);
        memcpy(s, t1, pp * sizeof(double));
    }
    free(w);
    return status;
}

/* s's first n rows, first wide columns (row stride p): D dt = [A | Bc] dt, the continuous model over the step (the
 * rest of s left as it is, zero). */
static void derivative_times(const bear_model *md, double dt, double *s, int p)
{
    for (int i = 0; i < md->n; i++)
        for (int32_t e = md->D.indptr[i]; e < md->D.indptr[i + 1]; e++)
            s[(size_t)i * p + md->D.indices[e]] = md->D.data[e] * dt;
}

/* F of the step dt from the continuous model: expm([[A, Bc], [0, 0]] dt)'s first n rows. */
static int pade_transition(bear_model *md, double dt, double *F)
{
    int n = md->n, p = md->wide;
    double *s = calloc((size_t)p * p, sizeof(double));
    if (s == NULL)
        return fail(md, "out of memory");
    derivative_times(md, dt, s, p);
    int status = expm(s, p);
    if (!status)
        memcpy(F, s, (size_t)n * p * sizeof(double));
    free(s);
    return status ? fail(md, "the matrix exponential of a step of %.17g s failed", dt) : 0;
}

static const double *pade(bear_model *md, double dt)
{
    int fresh;
    cached *c = lookup(md, md->pade_cache, PADE_CACHE, dt, (size_t)md->n * md->wide, &fresh);
    if (c == NULL) {
        fail(md, "out of memory");
        return NULL;
    }
    if (fresh) {
        size_t count = (size_t)md->n * md->wide;
        double *f = malloc(count * sizeof(double));
        if (f == NULL || pade_transition(md, dt, f)) {
            if (f == NULL)
                fail(md, "out of memory");
            free(f);
            free(c->a);
            c->a = NULL;
            return NULL;
        }
        transpose(f, c->a, md->n, md->wide);
        free(f);
    }
    return c->a; /* F^T */
}

static int check_dt(bear_model *md, double dt)
{
    if (!(dt > 0.0 && isfinite(dt)))
        return fail(md, "step dt must be a positive finite number of seconds, got %.17g", dt);
    return 0;
}

/* Fc (n x wide): the compact transition of a step of dt s (held, Pade or modal). */
static int compact_transition(bear_model *md, double dt, double *fc)
{
    int n = md->n, wide = md->wide, cols = n + 4;
    int h = held_index(md, dt);
    if (h >= 0) { /* [I + Phi A | Phi Bc] = I's columns + Phi D */
        const double *phi = md->held_Phi + (size_t)h * n * n;
        for (int i = 0; i < n; i++) {
            double *row = fc + (size_t)i * wide;
            for (int j = 0; j < wide; j++)
                row[j] = 0.0;
            row[i] = 1.0;
            for (int k = 0; k < n; k++) {
                double p = phi[(size_t)i * n + k];
                for (int32_t e = md->D.indptr[k]; e < md->D.indptr[k + 1]; e++)
                    row[md->D.indices[e]] += p * md->D.data[e];
            }
        }
        return 0;
    }
    if (md->lam == NULL) {
        const double *f = pade(md, dt);
        if (f == NULL)
            return 1;
        transpose(f, fc, wide, n);
        return 0;
    }
    const double *factors = modal_factors(md, dt);
    if (factors == NULL)
        return 1;
    for (int i = 0; i < n; i++) {
        double *row = fc + (size_t)i * wide;
        for (int j = 0; j < wide; j++)
            row[j] = 0.0;
        for (int k = 0; k < n; k++) {
            double ve = md->V[(size_t)i * n + k] * factors[k], vp = md->V[(size_t)i * n + k] * factors[n + k];
            const double *vinv = md->Vinv + (size_t)k * n, *q = md->Q + (size_t)k * cols;
            for (int j = 0; j < n; j++)
                row[j] += ve * vinv[j];
            for (int j = 0; j < cols; j++)
                row[n + j] += vp * q[j];
        }
    }
    return 0;
}

int bear_transition(bear_model *md, double dt, double *F)
{
    int n = md->n, size = md->size, wide = md->wide, lead = n + 4;
    if (check_dt(md, dt))
        return 1;
    double *fc = malloc((size_t)n * wide * sizeof(double));
    if (fc == NULL)
        return fail(md, "out of memory");
    if (compact_transition(md, dt, fc)) {
        free(fc);
        return 1;
    }
    /* F = [Fc's first n + 4 columns | Fc's heat columns times the heat map] */
    for (int i = 0; i < n; i++) {
        const double *rc = fc + (size_t)i * wide;
        double *row = F + (size_t)i * size;
        memcpy(row, rc, (size_t)lead * sizeof(double));
        for (int j = lead; j < size; j++)
            row[j] = 0.0;
        for (int k = 0; k < n; k++)
            for (int32_t e = md->heat.indptr[k]; e < md->heat.indptr[k + 1]; e++)
                row[lead + md->heat.indices[e]] += rc[lead + k] * md->heat.data[e];
    }
    free(fc);
    return 0;
}

/* y (copies x n) = M z_c for each copy c of z (copies x stride; its first `count` entries), M^T given (count x
 * n), y's first `rows` entries of each copy only (the rest untouched): sums of M's columns scaled by z, four
 * columns at a time (y is loaded and stored once per four), each group serving every copy while it is in cache,
 * groups whose z are all zero skipped (nights, no occupants). */
#define COLUMNS_BODY                                                                                           \
    {                                                                                                          \
        for (int c = 0; c < copies; c++)                                                                       \
            for (int i = 0; i < rows; i++)                                                                     \
                y[(size_t)c * n + i] = 0.0;                                                                    \
        int j = 0;                                                                                             \
        for (; j + 4 <= count; j += 4) {                                                                       \
            const double *restrict c0 = mt + (size_t)j * n, *restrict c1 = c0 + n, *restrict c2 = c1 + n,      \
                                   *restrict c3 = c2 + n;                                                      \
            for (int c = 0; c < copies; c++) {                                                                 \
                const double *zc = z + (size_t)c * stride + j;                                                 \
                double z0 = zc[0], z1 = zc[1], z2 = zc[2], z3 = zc[3];                                         \
                if (z0 == 0.0 && z1 == 0.0 && z2 == 0.0 && z3 == 0.0)                                          \
                    continue;                                                                                  \
                double *restrict yc = y + (size_t)c * n;                                                       \
                for (int i = 0; i < rows; i++)                                                                 \
                    yc[i] += c0[i] * z0 + c1[i] * z1 + c2[i] * z2 + c3[i] * z3;                                \
            }                                                                                                  \
        }                                                                                                      \
        for (; j < count; j++) {                                                                               \
            const double *col = mt + (size_t)j * n;                                                            \
            for (int c = 0; c < copies; c++) {                                                                 \
                double zj = z[(size_t)c * stride + j];                                                         \
                if (zj == 0.0)                                                                                 \
                    continue;                                                                                  \
                double *yc = y + (size_t)c * n;                                                                \
                for (int i = 0; i < rows; i++)                                                                 \
                    yc[i] += col[i] * zj;                                                                      \
            }                                                                                                  \
        }                                                                                                      \
    }

static void columns_baseline(const double *restrict mt, const double *restrict z, int stride, int count, int n,
                             int rows, int copies, double *restrict y) COLUMNS_BODY

#if BEAR_AVX2
/* The same loops compiled for AVX2 where the processor has it (checked at run time, so that the library
 * assumes nothing beyond x86-64's baseline): twice the lanes, the same operations in the same order (ISO C
 * forbids contracting them into fused multiply-adds), so the same numbers. */
__attribute__((target("avx2"))) static void columns_avx2(const double *restrict mt, const double *restrict z,
                                                          int stride, int count, int n, int rows, int copies,
                                                          double *restrict y) COLUMNS_BODY

#endif

static void columns(const double *mt, const double *z, int stride, int count, int n, int rows, int copies,
                    double *y)
{
    CHOSEN(columns)(mt, z, stride, count, n, rows, copies, y);
}

/* x_next's first `rows` entries of each of `copies` (<= BLOCK) compact vectors zc of a held step h: zc's state
 * + Phi (D zc), as A_d = I + Phi A and B_d = Phi Bc (Phi the integral of expm(A s) over the step): Phi is n x n
 * where F is n x (2n + 4), and D is sparse, so the step reads half the memory. */
static void held_apply(bear_model *md, int h, const double *zc, int copies, int rows, double *x_next)
{
    int n = md->n, wide = md->wide;
    double *f = md->y2;
    csr_copies(md, &md->D, n, wide, zc, (size_t)wide, copies, f, (size_t)n);
    columns(md->held_PhiT + (size_t)h * n * n, f, n, n, n, rows, copies, x_next);
    for (int c = 0; c < copies; c++)
        for (int i = 0; i < rows; i++)
            x_next[(size_t)c * n + i] += zc[(size_t)c * wide + i];
}

/* y's first `rows` entries of F(dt) zc for `copies` (<= BLOCK) compact vectors where F's rows can be taken alone
 * (a held or a Pade size): 0; 1 for a modal size (nothing done: its product takes every row, `apply`); -1 on
 * failure. */
static int direct_rows(bear_model *md, double dt, const double *zc, int copies, int rows, double *y)
{
    int h = held_index(md, dt);
    if (h >= 0) {
        held_apply(md, h, zc, copies, rows, y);
        return 0;
    }
    if (md->lam != NULL)
        return 1;
    const double *ft = pade(md, dt);
    if (ft == NULL)
        return -1;
    columns(ft, zc, md->wide, md->wide, md->n, rows, copies, y);
    return 0;
}

/* zc (copies x wide): the compact step vectors of `copies` (<= BLOCK) vectors z (copies x size), z up to the
 * occupants' entry, then the heat per state node. */
static void compact(bear_model *md, const double *z, int copies, double *zc)
{
    int n = md->n, lead = n + 4, wide = md->wide, size = md->size;
    for (int c = 0; c < copies; c++)
        memcpy(zc + (size_t)c * wide, z + (size_t)c * size, (size_t)lead * sizeof(double));
    csr_copies(md, &md->heat, n, md->tail, z + lead, (size_t)size, copies, zc + lead, (size_t)wide);
}

/* x_next (copies x n) = F(dt) zc for `copies` (<= BLOCK) compact vectors: the held Phi (`held_apply`), the Pade
 * F, or modally V (e (V^-1 x) + phi (V^-1 Bc zc_rest)). */
static int apply(bear_model *md, double dt, const double *zc, int copies, double *x_next)
{
    int n = md->n, wide = md->wide, modal = direct_rows(md, dt, zc, copies, n, x_next);
    if (modal <= 0)
        return modal < 0;
    const double *factors = modal_factors(md, dt);
    if (factors == NULL)
        return 1;
    double *y1 = md->y1, *y2 = md->y2, *y3 = md->y3;
    columns(md->Vinv_T, zc, wide, n, n, n, copies, y2);
    columns(md->Q_T, zc + n, wide, wide - n, n, n, copies, y3);
    for (int c = 0; c < copies; c++)
        for (int k = 0; k < n; k++) {
            size_t i = (size_t)c * n + k;
            y1[i] = factors[k] * y2[i] + factors[n + k] * y3[i];
        }
    columns(md->V_T, y1, n, n, n, n, copies, x_next);
    return 0;
}

int bear_step(bear_model *md, double dt, double t, const double *x, double t_out, double t_ground, double ghi,
              double dni, double dhi, const double *q_air, double activity, const double *occupants,
              int internal_gains, int people, double *x_next)
{
    md->error[0] = '\0';
    if (check_dt(md, dt))
        return 1;
    if (vector(md, md->z, t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains,
               people, 0.0))
        return 1;
    compact(md, md->z, 1, md->zc);
    return apply(md, dt, md->zc, 1, x_next);
}

/* G^T (cols x n) of a step of dt s for a model without modes: G, the ramp's compact input columns, is the top
 * right block of expm([[A dt, Bc dt, 0], [0, 0, I], [0, 0, 0]]) (discretize.ramp). */
static const double *pade_ramp(bear_model *md, double dt)
{
    int fresh, n = md->n, cols = md->wide - n, p = n + 2 * cols;
    cached *c = lookup(md, md->ramp_cache, PADE_CACHE, dt, (size_t)cols * n, &fresh);
    if (c == NULL) {
        fail(md, "out of memory");
        return NULL;
    }
    if (fresh) {
        double *s = calloc((size_t)p * p, sizeof(double));
        int status = s == NULL;
        if (!status) {
            derivative_times(md, dt, s, p);
            for (int j = 0; j < cols; j++)
                s[(size_t)(n + j) * p + n + cols + j] = 1.0;
            status = expm(s, p);
        }
        if (!status)
            for (int i = 0; i < n; i++)
                for (int j = 0; j < cols; j++)
                    c->a[(size_t)j * n + i] = s[(size_t)i * p + n + cols + j];
        free(s);
        if (status) {
            free(c->a);
            c->a = NULL;
            fail(md, "the ramp's matrix exponential of a step of %.17g s failed", dt);
            return NULL;
        }
    }
    return c->a;
}

/* G^T (cols x n) of a held step of dt s of a model with modes: G = V diag(r) V^-1 Bc formed once, on the ramp's
 * first use. A held size is the one an FMU steps at: one product with G a ramp, where the modal one takes two
 * (V^-1 Bc d, then V), and the FMU's step under its embedded weather takes two ramps. */
static const double *held_ramp(bear_model *md, double dt)
{
    int fresh, n = md->n, cols = md->wide - n;
    const double *factors = modal_factors(md, dt);
    if (factors == NULL)
        return NULL;
    cached *c = lookup(md, md->ramp_cache, PADE_CACHE, dt, (size_t)cols * n, &fresh);
    double *scaled = c != NULL && fresh ? malloc((size_t)cols * n * sizeof(double)) : NULL;
    if (c == NULL || (fresh && scaled == NULL)) {
        if (c != NULL) {
            free(c->a);
            c->a = NULL;
        }
        fail(md, "out of memory");
        return NULL;
    }
    if (fresh) {
        for (int j = 0; j < cols; j++)
            for (int k = 0; k < n; k++)
                scaled[(size_t)j * n + k] = md->Q_T[(size_t)j * n + k] * factors[2 * n + k];
        matmul(scaled, md->V_T, c->a, cols, n, n);
        free(scaled);
    }
    return c->a;
}

/* x_next (n) += G d: d (cols) the change of the compact vector's input entries over the step; modally
 * V (r (V^-1 Bc d)) at a size the block does not hold, else G itself (`held_ramp`, or the Pade G). */
static int add_ramp(bear_model *md, double dt, const double *d, double *x_next)
{
    int n = md->n, cols = md->wide - n;
    double *y = md->y2;
    if (md->lam != NULL && held_index(md, dt) < 0) {
        const double *factors = modal_factors(md, dt);
        if (factors == NULL)
            return 1;
        columns(md->Q_T, d, cols, cols, n, n, 1, md->y3);
        for (int k = 0; k < n; k++)
            md->y1[k] = factors[2 * n + k] * md->y3[k];
        columns(md->V_T, md->y1, n, n, n, n, 1, y);
    } else {
        const double *gt = md->lam != NULL ? held_ramp(md, dt) : pade_ramp(md, dt);
        if (gt == NULL)
            return 1;
        columns(gt, d, cols, cols, n, n, 1, y);
    }
    for (int i = 0; i < n; i++)
        x_next[i] += y[i];
    return 0;
}

int bear_step_ramp(bear_model *md, double dt, double t, const double *x, double t_out, double t_ground,
                   double ghi, double dni, double dhi, const double *end, const double *q_air, double activity,
                   const double *occupants, int internal_gains, int people, double *x_next)
{
    int n = md->n, cols = md->wide - md->n;
    md->error[0] = '\0';
    if (check_dt(md, dt))
        return 1;
    if (vector(md, md->z, t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains,
               people, 0.0))
        return 1;
    compact(md, md->z, 1, md->zc);
    if (apply(md, dt, md->zc, 1, md->x_held))
        return 1;
    /* the predictor, with the end vector at the start state, then the corrector, at the predicted end state
     * (step.Step.step); x is read into the vectors, so x_next may be x */
    const double *at = x;
    for (int pass = 0; pass < 2; pass++) {
        if (vector(md, md->z_end, t, at, end[0], t_ground, end[1], end[2], end[3], q_air, activity, occupants,
                   internal_gains, people, dt))
            return 1;
        compact(md, md->z_end, 1, md->zc_end);
        for (int j = 0; j < cols; j++)
            md->zc_end[n + j] -= md->zc[n + j];
        memcpy(md->x_end, md->x_held, (size_t)n * sizeof(double));
        if (add_ramp(md, dt, md->zc_end + n, md->x_end))
            return 1;
        at = md->x_end;
    }
    memcpy(x_next, md->x_end, (size_t)n * sizeof(double));
    return 0;
}

int bear_vector(bear_model *md, double t, const double *x, double t_out, double t_ground, double ghi, double dni,
                double dhi, const double *q_air, double activity, const double *occupants, int internal_gains,
                int people, double *z)
{
    md->error[0] = '\0';
    memset(z, 0, (size_t)md->size * sizeof *z);
    return vector(md, z, t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains, people,
                  0.0);
}

int bear_step_batch(bear_model *md, double dt, int copies, const double *t, const double *x,
                    const double *weather, const double *q_air, const double *activity, const double *occupants,
                    int internal_gains, int people, double *x_next)
{
    int n = md->n, m = md->m;
    md->error[0] = '\0';
    if (check_dt(md, dt))
        return 1;
    if (copies < 0)
        return fail(md, "a batch of %d copies", copies);
    /* BLOCK copies at a time: their vectors are made (reading their x) before their x_next is written, so
     * x_next may be x */
    for (int first = 0; first < copies; first += BLOCK) {
        int count = copies - first < BLOCK ? copies - first : BLOCK;
        int hours[BLOCK];
        for (int c = 0; c < count; c++) {
            const double *wc = weather + (size_t)(first + c) * 5;
            if (vector_begin(md, md->z + (size_t)c * md->size, t[first + c], x + (size_t)(first + c) * n, wc[0],
                             wc[1], wc[2], wc[3], wc[4], q_air ? q_air + (size_t)(first + c) * m : NULL,
                             internal_gains, people, 0.0, hours + c, md->airflow + (size_t)c * m))
                return 1;
        }
        if (md->envelope)
            faces(md, md->z, count, md->t_nodes);
        for (int c = 0; c < count; c++)
            vector_end(md, md->z + (size_t)c * md->size, hours[c], md->airflow + (size_t)c * m,
                       md->t_nodes + (size_t)c * md->n_rows, activity[first + c],
                       occupants ? occupants + (size_t)(first + c) * m : NULL);
        compact(md, md->z, count, md->zc);
        if (apply(md, dt, md->zc, count, x_next + (size_t)first * n))
            return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------ ideal controller */

#define BAND_TOLERANCE 1e-9 /* K: compare.BAND_TOLERANCE, how far past the band a zone left out may end */

/* compare._band_heat: q (m, W) putting the controlled zones at the band's nearest bound where their free end-of-step
 * temperature leaves it, the zones out of band solved together on the response b (m x m, degC per W; w->b_t its
 * transpose), re-checking the others until none is out. */
static int band_heat(bear_model *md, const double *free_t, const unsigned char *controlled, double heating,
                     double cooling, band_work *w, double *q)
{
    int m = md->m;
    for (int i = 0; i < m; i++) {
        w->on[i] = controlled[i] && (free_t[i] < heating || free_t[i] > cooling);
        w->target[i] = free_t[i] < heating ? heating : cooling;
    }
    for (int pass = 0; pass <= m; pass++) {
        int p = 0;
        for (int i = 0; i < m; i++) {
            q[i] = 0.0;
            if (w->on[i])
                w->idx[p++] = i;
        }
        if (p == 0)
            return 0;
        for (int r = 0; r < p; r++) {
            for (int c = 0; c < p; c++)
                w->a[(size_t)r * p + c] = w->b_t[(size_t)w->idx[c] * m + w->idx[r]];
            w->rhs[r] = w->target[w->idx[r]] - free_t[w->idx[r]];
        }
        if (solve(w->a, w->rhs, p, 1))
            return fail(md, "the ideal controller's zones have a singular response to their heat");
        for (int r = 0; r < p; r++)
            q[w->idx[r]] = w->rhs[r];
        int out = 0;
        for (int i = 0; i < m; i++) {
            double after = free_t[i];
            for (int j = 0; j < m; j++)
                after += w->b_t[(size_t)j * m + i] * q[j];
            if (controlled[i] && !w->on[i] && (after < heating - BAND_TOLERANCE || after > cooling + BAND_TOLERANCE)) {
                w->target[i] = after < heating ? heating : cooling;
                w->on[i] = 1;
                out = 1;
            }
        }
        if (!out)
            return 0;
    }
    return 0;
}

/* One controlled step: the free step from x into free_t, the zones' response R (m x m, degC per W) to their air
 * nodes' heat (Step.response: response_t, F's zone-air rows over z's air and film blocks transposed, times what
 * one more W changes there), the band's heat q (if on) and, if advance, x at the step's end with it. At a held or
 * Pade size the band is judged on the zone-air rows alone (the first m, the zones' air nodes) and x is one
 * product, of the free or the heated compact vector; modally x is the free step and, heated, F times the change
 * of the compact vector. */
static int ideal_step(bear_model *md, double dt, double t, double *x, const double *site, const double *q_other,
                      const double *occupants, int internal_gains, const double *response_t,
                      const unsigned char *controlled, double heating, double cooling, int on, int advance, double *q)
{
    band_work *w = &md->band;
    double *free_t = w->free_t;
    int n = md->n, m = md->m, air = md->off[BEAR_BLOCK_AIR], films = md->off[BEAR_BLOCK_FILMS];
    if (vector(md, md->z, t, x, site[0], site[1], site[2], site[3], site[4], q_other, site[5], occupants,
               internal_gains, 1, 0.0))
        return 1;
    compact(md, md->z, 1, md->zc);
    int modal = direct_rows(md, dt, md->zc, 1, m, free_t);
    if (modal < 0 || (modal && apply(md, dt, md->zc, 1, free_t)))
        return 1;
    int heated = 0, leaves = 0;
    for (int a = 0; a < m; a++) {
        q[a] = 0.0;
        leaves |= controlled[a] && (free_t[a] < heating || free_t[a] > cooling);
    }
    if (on && leaves) { /* the response only where a zone needs heat: band_heat gives none otherwise */
        if (md->envelope) {
            for (int a = 0; a < m; a++)
                w->more[a] = q_other[a] + 1.0;
            if (vector(md, md->z_end, t, x, site[0], site[1], site[2], site[3], site[4], w->more, site[5],
                       occupants, internal_gains, 1, 0.0))
                return 1;
        }
        for (int j = 0; j < m; j++)
            w->d_air[j] = md->envelope ? md->z_end[air + j] - md->z[air + j] : 1.0;
        for (int f = 0; f < md->n_in; f++)
            w->d_film[f] = md->z_end[films + f] - md->z[films + f];
        for (int j = 0; j < m; j++) { /* b's column j: zone j's air column, then its films' in their order */
            double *bt = w->b_t + (size_t)j * m, d = w->d_air[j];
            const double *r = response_t + (size_t)j * m;
            for (int i = 0; i < m; i++)
                bt[i] = r[i] * d;
            for (int e = w->zone_first[j]; e < w->zone_first[j + 1]; e++) {
                int f = w->zone_films[e];
                r = response_t + (size_t)(m + f) * m;
                d = w->d_film[f];
                for (int i = 0; i < m; i++)
                    bt[i] += r[i] * d;
            }
        }
        if (band_heat(md, free_t, controlled, heating, cooling, w, q))
            return 1;
        for (int a = 0; a < m; a++)
            heated |= q[a] != 0.0;
    }
    if (!advance)
        return 0;
    if (!heated) {
        if (!modal)
            return direct_rows(md, dt, md->zc, 1, n, x) != 0;
        memcpy(x, free_t, (size_t)n * sizeof *x);
        return 0;
    }
    for (int a = 0; a < m; a++)
        w->more[a] = q_other[a] + q[a];
    if (vector(md, md->z, t, x, site[0], site[1], site[2], site[3], site[4], w->more, site[5], occupants,
               internal_gains, 1, 0.0))
        return 1;
    compact(md, md->z, 1, md->zc_end);
    if (!modal)
        return direct_rows(md, dt, md->zc_end, 1, n, x) != 0;
    /* the heated step is the free one and F times the change of the compact vector, which only the heat of
     * the air nodes and of their zones' films takes: the product skips the rest, zeros */
    for (int j = 0; j < md->wide; j++)
        md->zc_end[j] -= md->zc[j];
    if (apply(md, dt, md->zc_end, 1, md->x_held))
        return 1;
    for (int i = 0; i < n; i++)
        x[i] = free_t[i] + md->x_held[i];
    return 0;
}

/* The controller's workspace, allocated on first use; 1 (the error set) if out of memory. */
static int band_ready(bear_model *md)
{
    band_work *w = &md->band;
    if (w->b_t != NULL)
        return 0;
    int m = md->m, bad = 0;
    w->b_t = alloc((size_t)m * m, &bad);
    w->a = alloc((size_t)m * m, &bad);
    w->rhs = alloc((size_t)m, &bad);
    w->target = alloc((size_t)m, &bad);
    w->more = alloc((size_t)m, &bad);
    w->d_air = alloc((size_t)m, &bad);
    w->d_film = alloc((size_t)md->n_in, &bad);
    w->free_t = alloc((size_t)md->n, &bad);
    w->idx = malloc((size_t)m * sizeof *w->idx);
    w->zone_films = malloc((size_t)(md->n_in ? md->n_in : 1) * sizeof *w->zone_films);
    w->zone_first = malloc(((size_t)m + 1) * sizeof *w->zone_first);
    w->on = malloc((size_t)m);
    if (!bad && w->idx != NULL && w->zone_films != NULL && w->zone_first != NULL && w->on != NULL
        && !sort_by_key(md->films_air, md->n_in, m, w->zone_films, w->zone_first))
        return 0;
    band_release(w);
    return fail(md, "out of memory");
}

int bear_ideal_loads(bear_model *md, double dt, int steps, const double *t, double *x, const double *site,
                     const double *q_other, const double *occupants, int internal_gains, const double *response_t,
                     const unsigned char *controlled, double heating, double cooling, const unsigned char *active,
                     double *q)
{
    int m = md->m;
    md->error[0] = '\0';
    if (check_dt(md, dt))
        return 1;
    if (steps < 0)
        return fail(md, "an ideal-loads run of %d steps", steps);
    int status = band_ready(md);
    for (int k = 0; k < steps && !status; k++)
        status = ideal_step(md, dt, t[k], x, site + (size_t)k * 6, q_other + (size_t)k * m,
                            occupants ? occupants + (size_t)k * m : NULL, internal_gains, response_t, controlled,
                            heating, cooling, active[k], 1, q + (size_t)k * m);
    return status;
}

int bear_ideal_heat(bear_model *md, double dt, double t, const double *x, const double *site, const double *q_other,
                    const double *occupants, int internal_gains, const double *response_t,
                    const unsigned char *controlled, double heating, double cooling, double *q)
{
    md->error[0] = '\0';
    if (check_dt(md, dt))
        return 1;
    /* ideal_step reads x and, not advancing, leaves it as it was */
    return band_ready(md) || ideal_step(md, dt, t, (double *)x, site, q_other, occupants, internal_gains, response_t,
                                        controlled, heating, cooling, 1, 0, q);
}
