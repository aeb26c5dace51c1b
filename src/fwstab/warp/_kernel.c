/*
 * fwstab.warp._kernel: the stabilizing warp of 8-bit planes straight from a coarse map (no dense maps).
 *
 * warp(srcs, dsts, grid, spacing, borders)
 *   srcs     sequence of 2-D uint8 buffers, all the same shape (Hs, Ws), any row stride (unit pixel stride)
 *   dsts     sequence of the same length of writable 2-D uint8 buffers, all the same shape (h, w)
 *   grid     C-contiguous float32 buffer (Hc, Wc, 2): source pixel (u, v) of output pixel
 *            (j * spacing - 0.5, i * spacing - 0.5); Wc >= (w - 0.5) / spacing + 1 (rows likewise)
 *   spacing  the grid spacing in output pixels (a positive integer)
 *   borders  sequence of ints, the value of each plane outside its source
 *
 * Per output pixel (x, y) the source point is the bilinear interpolation of the grid at ((x + 0.5) / spacing,
 * (y + 0.5) / spacing) -- exactly what cv2.resize(INTER_LINEAR) by the factor `spacing`, cropped by
 * spacing / 2, makes of the grid -- and the plane is sampled there bilinearly as cv2.remap(INTER_LINEAR,
 * BORDER_CONSTANT) does: the point quantized to 1/32 px, integer weights, each of the four taps that falls
 * outside the source taking the border value. The source point is computed incrementally along each row
 * (two additions per pixel) and shared by all the planes (U and V of 4:2:0 in one pass). The GIL is released
 * while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define MAX_PLANES 4
/* the largest plane side, grid side and spacing accepted (int arithmetic stays far from overflow) */
#define PLANE_MAX (1 << 20)
#define FRAC_BITS 5
#define FRAC (1 << FRAC_BITS)
/* source points beyond this many pixels (or NaN) count as far outside */
#define FAR 1.0e6f
/* source rows ahead the AVX2 path prefetches (3: 4.2 -> 3.6 ms per 1080p frame here, cold source) */
#ifndef PREFETCH_ROWS
#define PREFETCH_ROWS 3
#endif
/* 0: the AVX2 path reads every tap with gathers (the row loads' baseline in docs/research/speed.md; build with
   CFLAGS=-DROW_LOADS=0) */
#ifndef ROW_LOADS
#define ROW_LOADS 1
#endif

typedef struct {
    const uint8_t *data;
    Py_ssize_t stride;
} SrcPlane;

typedef struct {
    uint8_t *data;
    Py_ssize_t stride;
} DstPlane;

static inline uint8_t tap(const SrcPlane *p, int x, int y, int ws, int hs, int border) {
    if ((unsigned)x < (unsigned)ws && (unsigned)y < (unsigned)hs) return p->data[(Py_ssize_t)y * p->stride + x];
    return (uint8_t)border;
}

/* one output pixel of every plane, sampled at source point (u, v) (any value, NaN included) */
static inline void sample_scalar(const SrcPlane *src, DstPlane *dst, const Py_ssize_t *off, int np, int ws, int hs,
                                 const int *borders, int x, float u, float v) {
    int xs, ys, fx, fy;
    if (u > -FAR && u < FAR && v > -FAR && v < FAR) {
        int iu = (int)lrintf(u * (float)FRAC), iv = (int)lrintf(v * (float)FRAC);
        xs = iu >> FRAC_BITS;
        ys = iv >> FRAC_BITS;
        fx = iu & (FRAC - 1);
        fy = iv & (FRAC - 1);
    } else {
        xs = ys = -2;
        fx = fy = 0;
    }
    int w00 = (FRAC - fx) * (FRAC - fy), w01 = fx * (FRAC - fy), w10 = (FRAC - fx) * fy, w11 = fx * fy;
    int inside = ws >= 2 && hs >= 2 && (unsigned)xs < (unsigned)(ws - 1) && (unsigned)ys < (unsigned)(hs - 1);
    for (int p = 0; p < np; p++) {
        int acc;
        if (inside) {
            const uint8_t *s = src[p].data + (Py_ssize_t)ys * src[p].stride + xs;
            const uint8_t *s1 = s + src[p].stride;
            acc = s[0] * w00 + s[1] * w01 + s1[0] * w10 + s1[1] * w11;
        } else {
            int b = borders[p];
            acc = tap(&src[p], xs, ys, ws, hs, b) * w00 + tap(&src[p], xs + 1, ys, ws, hs, b) * w01 +
                  tap(&src[p], xs, ys + 1, ws, hs, b) * w10 + tap(&src[p], xs + 1, ys + 1, ws, hs, b) * w11;
        }
        dst[p].data[off[p] + x] = (uint8_t)((acc + (1 << (2 * FRAC_BITS - 1))) >> (2 * FRAC_BITS));
    }
}

/* the source points (uu[x], vv[x]) of output row y: the grid interpolated to the row, then along it */
/* the grid interpolated to output row y: row[2 j], row[2 j + 1] = (u, v) at node column j */
static inline void grid_row(const float *grid, int wc, int hc, int spacing, int y, float *row) {
    const float inv = 1.0f / (float)spacing;
    float gy = ((float)y + 0.5f) * inv;
    int i = (int)gy;
    if (i > hc - 2) i = hc - 2;
    float ty = gy - (float)i;
    const float *g0 = grid + (size_t)i * wc * 2, *g1 = g0 + (size_t)wc * 2;
    for (int k = 0; k < 2 * wc; k++) row[k] = g0[k] + ty * (g1[k] - g0[k]);
}

/* the segment of grid row `row` from node j: output pixels x0 + k, k < n (n <= spacing), lie at t = tk[k] + shift
   between nodes jj and jj + 1 (jj = j but for the last column), their source point (u0 + t du, v0 + t dv) */
typedef struct {
    int n;
    float shift, u0, du, v0, dv;
} Segment;

static inline Segment segment(const float *row, int wc, int spacing, int w, int j, int x0) {
    Segment g;
    int jj = j > wc - 2 ? wc - 2 : j;
    g.n = w - x0 < spacing ? w - x0 : spacing;
    g.shift = (float)(j - jj);
    g.u0 = row[2 * jj], g.du = row[2 * jj + 2] - g.u0, g.v0 = row[2 * jj + 1], g.dv = row[2 * jj + 3] - g.v0;
    return g;
}

static inline void row_points(const float *grid, int wc, int hc, int spacing, int w, int y, float *row,
                              const float *tk, float *uu, float *vv) {
    grid_row(grid, wc, hc, spacing, y, row);
    for (int j = 0, x0 = 0; x0 < w; j++, x0 += spacing) {
        Segment g = segment(row, wc, spacing, w, j, x0);
        int n = g.n;
        float tshift = g.shift, u0 = g.u0, du = g.du, v0 = g.v0, dv = g.dv;
        for (int k = 0; k < n; k++) {
            float t = tk[k] + tshift;
            uu[x0 + k] = u0 + t * du;
            vv[x0 + k] = v0 + t * dv;
        }
    }
}

static void warp_scalar(const SrcPlane *src, DstPlane *dst, int np, int ws, int hs, int w, int h, const float *grid,
                        int wc, int hc, int spacing, const int *borders, float *row, const float *tk, float *uu,
                        float *vv) {
    for (int y = 0; y < h; y++) {
        row_points(grid, wc, hc, spacing, w, y, row, tk, uu, vv);
        Py_ssize_t off[MAX_PLANES];
        for (int p = 0; p < np; p++) off[p] = (Py_ssize_t)y * dst[p].stride;
        for (int x = 0; x < w; x++) sample_scalar(src, dst, off, np, ws, hs, borders, x, uu[x], vv[x]);
    }
}

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_AVX2_PATH 1

typedef struct {
    __m256 scale;
    __m256i fmask, pairs, xmax, ymax, zero, f32, half, span, one, last, pair_idx;
    int x0max, y0max;
} Consts;

/* output pixels x .. x + 7 of every plane from their source points (U, V).
   Common case (zoom >= 1, a small roll): every tap within 16 bytes of the leftmost lane's and on two or three
   consecutive source rows -- three row loads and byte shuffles per plane. Otherwise the two gathers per plane
   (they read 4 bytes from xs: 0 <= xs <= ws - 4 and 0 <= ys <= hs - 2), or the scalar path where a tap may fall
   outside the source. All three take the same taps with the same weights, so the same pixels. */
__attribute__((target("avx2,fma"))) static inline void block8(const SrcPlane *src, DstPlane *dst,
                                                              const Py_ssize_t *off, int np, int ws, int hs,
                                                              const int *borders, int x, __m256 U, __m256 V,
                                                              const Consts *c, int monotone) {
    __m256i iu = _mm256_cvtps_epi32(_mm256_mul_ps(U, c->scale));
    __m256i iv = _mm256_cvtps_epi32(_mm256_mul_ps(V, c->scale));
    __m256i xs = _mm256_srai_epi32(iu, FRAC_BITS), ys = _mm256_srai_epi32(iv, FRAC_BITS);
    __m256i fx = _mm256_and_si256(iu, c->fmask), fy = _mm256_and_si256(iv, c->fmask);
    /* int16 pairs per lane: weights (32 - fx, fx) and (32 - fy, fy) */
    __m256i wx = _mm256_or_si256(_mm256_sub_epi32(c->f32, fx), _mm256_slli_epi32(fx, 16));
    __m256i wy = _mm256_or_si256(_mm256_sub_epi32(c->f32, fy), _mm256_slli_epi32(fy, 16));
    /* (x0, y0): the smaller of lanes 0 and 7 -- the smallest of all when no lane's offset (d, dy) from it is
       negative; then x0 <= xs <= x0 + 14 and y0 <= ys <= y0 + 1 put every tap inside rows y0 .. y0 + 2 and
       bytes x0 .. x0 + 15, all in the source when 0 <= x0 <= ws - 16 and 0 <= y0 <= hs - 3. `monotone`: the
       points are U0 + t DU (V likewise) with t increasing along the lanes, so xs and ys are monotone in the lane
       (each float operation and the rounding are) and lanes 0 and 7 hold their extremes: four scalars decide.
       (Where a lane overflows int32, cvtps gives INT_MIN and a monotone U overflows at an end lane: x0 < 0.) */
    __m256i x0, y0, d, dy;
    int fast;
    if (monotone) {
        int xa = _mm256_cvtsi256_si32(xs), xb = _mm256_extract_epi32(xs, 7);
        int ya = _mm256_cvtsi256_si32(ys), yb = _mm256_extract_epi32(ys, 7);
        int xlo = xa < xb ? xa : xb, ylo = ya < yb ? ya : yb;
        fast = (xa < xb ? xb - xa : xa - xb) <= 14 && (ya < yb ? yb - ya : ya - yb) <= 1;
        x0 = _mm256_set1_epi32(xlo);
        y0 = _mm256_set1_epi32(ylo);
        d = _mm256_sub_epi32(xs, x0);
        dy = _mm256_sub_epi32(ys, y0);
    } else {
        x0 = _mm256_min_epi32(_mm256_permutevar8x32_epi32(xs, c->zero), _mm256_permutevar8x32_epi32(xs, c->last));
        y0 = _mm256_min_epi32(_mm256_permutevar8x32_epi32(ys, c->zero), _mm256_permutevar8x32_epi32(ys, c->last));
        d = _mm256_sub_epi32(xs, x0);
        dy = _mm256_sub_epi32(ys, y0);
        __m256i spread =
            _mm256_or_si256(_mm256_or_si256(_mm256_cmpgt_epi32(d, c->span), _mm256_cmpgt_epi32(c->zero, d)),
                            _mm256_or_si256(_mm256_cmpgt_epi32(dy, c->one), _mm256_cmpgt_epi32(c->zero, dy)));
        fast = _mm256_testz_si256(spread, spread);
    }
    int x0s = _mm256_cvtsi256_si32(x0), y0s = _mm256_cvtsi256_si32(y0);
    if (ROW_LOADS && fast && x0s >= 0 && x0s <= c->x0max && y0s >= 0 && y0s <= c->y0max) {
        /* per lane the bytes (d, -, d + 1, -): the int16 pair (p(xs), p(xs + 1)) of a row loaded from x0 */
        __m256i idx = _mm256_add_epi32(_mm256_add_epi32(d, _mm256_slli_epi32(d, 16)), c->pair_idx);
        /* lanes whose tap rows are (y0 + 1, y0 + 2) rather than (y0, y0 + 1): a blend, no branch (the mix of
           the two changes from block to block on a rolled frame and would be mispredicted) */
        __m256i lower = _mm256_cmpeq_epi32(dy, c->one);
        for (int p = 0; p < np; p++) {
            const uint8_t *s0 = src[p].data + (Py_ssize_t)y0s * src[p].stride + x0s;
            _mm_prefetch((const char *)s0 + PREFETCH_ROWS * src[p].stride, _MM_HINT_T0);
            __m256i q0 = _mm256_shuffle_epi8(_mm256_broadcastsi128_si256(_mm_loadu_si128((const __m128i *)s0)), idx);
            __m256i q1 = _mm256_shuffle_epi8(
                _mm256_broadcastsi128_si256(_mm_loadu_si128((const __m128i *)(s0 + src[p].stride))), idx);
            __m256i q2 = _mm256_shuffle_epi8(
                _mm256_broadcastsi128_si256(_mm_loadu_si128((const __m128i *)(s0 + 2 * src[p].stride))), idx);
            __m256i a = _mm256_madd_epi16(_mm256_blendv_epi8(q0, q1, lower), wx);
            __m256i b = _mm256_madd_epi16(_mm256_blendv_epi8(q1, q2, lower), wx);
            /* r = a (32 - fy) + b fy (a, b <= 8160 fit int16): the four-weight sum exactly */
            __m256i r = _mm256_madd_epi16(_mm256_or_si256(a, _mm256_slli_epi32(b, 16)), wy);
            r = _mm256_srli_epi32(_mm256_add_epi32(r, c->half), 2 * FRAC_BITS);
            __m128i p16 = _mm_packus_epi32(_mm256_castsi256_si128(r), _mm256_extracti128_si256(r, 1));
            _mm_storel_epi64((__m128i *)(dst[p].data + off[p] + x), _mm_packus_epi16(p16, p16));
        }
        return;
    }
    __m256i bad = _mm256_or_si256(_mm256_or_si256(_mm256_cmpgt_epi32(xs, c->xmax), _mm256_cmpgt_epi32(ys, c->ymax)),
                                  _mm256_or_si256(_mm256_cmpgt_epi32(c->zero, xs), _mm256_cmpgt_epi32(c->zero, ys)));
    if (!_mm256_testz_si256(bad, bad)) {
        float uu[8], vv[8];
        _mm256_storeu_ps(uu, U);
        _mm256_storeu_ps(vv, V);
        for (int k = 0; k < 8; k++) sample_scalar(src, dst, off, np, ws, hs, borders, x + k, uu[k], vv[k]);
        return;
    }
    /* (ys, xs) int16 pairs for the offsets */
    __m256i yx = _mm256_or_si256(ys, _mm256_slli_epi32(xs, 16));
    for (int p = 0; p < np; p++) {
        /* ys * stride + xs in one multiply-add (strides < 32768: checked by the caller) */
        __m256i o = _mm256_madd_epi16(yx, _mm256_set1_epi32((int)src[p].stride | (1 << 16)));
        /* the source line a few output rows down reads next: fetch it ahead (the tilted access pattern of a
           rotated frame defeats the hardware prefetcher) */
        const char *ahead = (const char *)src[p].data + PREFETCH_ROWS * src[p].stride;
        _mm_prefetch(ahead + _mm_cvtsi128_si32(_mm256_castsi256_si128(o)), _MM_HINT_T0);
        __m256i g0 = _mm256_i32gather_epi32((const int *)src[p].data, o, 1);
        __m256i g1 = _mm256_i32gather_epi32((const int *)(src[p].data + src[p].stride), o, 1);
        /* bytes (p00, p01) -> int16 pair; a = p00 (32 - fx) + p01 fx; b likewise one row down */
        __m256i a = _mm256_madd_epi16(_mm256_shuffle_epi8(g0, c->pairs), wx);
        __m256i b = _mm256_madd_epi16(_mm256_shuffle_epi8(g1, c->pairs), wx);
        /* r = a (32 - fy) + b fy (a, b <= 8160 fit int16): the four-weight sum exactly */
        __m256i r = _mm256_madd_epi16(_mm256_or_si256(a, _mm256_slli_epi32(b, 16)), wy);
        r = _mm256_srli_epi32(_mm256_add_epi32(r, c->half), 2 * FRAC_BITS);
        __m128i p16 = _mm_packus_epi32(_mm256_castsi256_si128(r), _mm256_extracti128_si256(r, 1));
        _mm_storel_epi64((__m128i *)(dst[p].data + off[p] + x), _mm_packus_epi16(p16, p16));
    }
}

__attribute__((target("avx2,fma"))) static void warp_avx2(const SrcPlane *src, DstPlane *dst, int np, int ws,
                                                           int hs, int w, int h, const float *grid, int wc, int hc,
                                                           int spacing, const int *borders, float *row,
                                                           const float *tk, float *uu, float *vv) {
    Consts c;
    c.scale = _mm256_set1_ps((float)FRAC);
    c.fmask = _mm256_set1_epi32(FRAC - 1);
    c.pairs = _mm256_setr_epi8(0, -128, 1, -128, 4, -128, 5, -128, 8, -128, 9, -128, 12, -128, 13, -128, 0, -128, 1,
                               -128, 4, -128, 5, -128, 8, -128, 9, -128, 12, -128, 13, -128);
    c.xmax = _mm256_set1_epi32(ws - 4);
    c.ymax = _mm256_set1_epi32(hs - 2);
    c.zero = _mm256_setzero_si256();
    c.f32 = _mm256_set1_epi32(FRAC);
    c.half = _mm256_set1_epi32(1 << (2 * FRAC_BITS - 1));
    c.span = _mm256_set1_epi32(14);
    c.one = _mm256_set1_epi32(1);
    c.last = _mm256_set1_epi32(7);
    c.pair_idx = _mm256_set1_epi32((int)0x80018000u);
    c.x0max = ws - 16;
    c.y0max = hs - 3;
    for (int y = 0; y < h; y++) {
        Py_ssize_t off[MAX_PLANES];
        for (int p = 0; p < np; p++) off[p] = (Py_ssize_t)y * dst[p].stride;
        if (spacing % 8 == 0) {
            /* the source points of 8 pixels at a time in registers: the same float operations as row_points
               (t = tk + shift, u0 + t du), so the same points bit for bit, without the round trip through memory */
            grid_row(grid, wc, hc, spacing, y, row);
            for (int j = 0, x0 = 0; x0 < w; j++, x0 += spacing) {
                Segment g = segment(row, wc, spacing, w, j, x0);
                int n = g.n;
                float tshift = g.shift, u0 = g.u0, du = g.du, v0 = g.v0, dv = g.dv;
                __m256 U0 = _mm256_set1_ps(u0), DU = _mm256_set1_ps(du), V0 = _mm256_set1_ps(v0);
                __m256 DV = _mm256_set1_ps(dv), SH = _mm256_set1_ps(tshift);
                int k = 0;
                for (; k + 8 <= n; k += 8) {
                    __m256 t = _mm256_add_ps(_mm256_loadu_ps(tk + k), SH);
                    block8(src, dst, off, np, ws, hs, borders, x0 + k, _mm256_add_ps(U0, _mm256_mul_ps(t, DU)),
                           _mm256_add_ps(V0, _mm256_mul_ps(t, DV)), &c, 1);
                }
                for (; k < n; k++) {
                    float t = tk[k] + tshift;
                    sample_scalar(src, dst, off, np, ws, hs, borders, x0 + k, u0 + t * du, v0 + t * dv);
                }
            }
            continue;
        }
        row_points(grid, wc, hc, spacing, w, y, row, tk, uu, vv);
        int x = 0;
        for (; x + 8 <= w; x += 8)
            block8(src, dst, off, np, ws, hs, borders, x, _mm256_loadu_ps(uu + x), _mm256_loadu_ps(vv + x), &c, 0);
        for (; x < w; x++) sample_scalar(src, dst, off, np, ws, hs, borders, x, uu[x], vv[x]);
    }
}
#endif

static int use_avx2(void) {
#ifdef HAVE_AVX2_PATH
    static int cached = -1;
    if (cached < 0) {
        __builtin_cpu_init();
        cached = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    }
    return cached;
#else
    return 0;
#endif
}

static int get_plane(PyObject *obj, Py_buffer *view, int writable, const char *what) {
    int flags = PyBUF_STRIDES | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->ndim != 2 || view->itemsize != 1 || (view->format && strcmp(view->format, "B") != 0)) {
        PyErr_Format(PyExc_ValueError, "%s must be a 2-D uint8 array", what);
        PyBuffer_Release(view);
        return -1;
    }
    if (view->strides[1] != 1 || view->strides[0] < view->shape[1]) {
        PyErr_Format(PyExc_ValueError, "%s must have unit pixel stride and positive row stride", what);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *kernel_warp(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *srcs_obj, *dsts_obj, *grid_obj, *borders_obj;
    int spacing, simd = 1;
    if (!PyArg_ParseTuple(args, "OOOiO|p", &srcs_obj, &dsts_obj, &grid_obj, &spacing, &borders_obj, &simd))
        return NULL;
    if (spacing < 1) return PyErr_Format(PyExc_ValueError, "spacing must be >= 1, got %d", spacing);
    /* own tuples: nothing the caller holds (a border's __index__ emptying a list) can change them under us */
    PyObject *srcs = PySequence_Tuple(srcs_obj);
    if (!srcs) return NULL;
    PyObject *dsts = PySequence_Tuple(dsts_obj);
    if (!dsts) {
        Py_DECREF(srcs);
        return NULL;
    }
    PyObject *bords = PySequence_Tuple(borders_obj);
    if (!bords) {
        Py_DECREF(srcs);
        Py_DECREF(dsts);
        return NULL;
    }
    Py_ssize_t np = PyTuple_GET_SIZE(srcs);
    Py_buffer sv[MAX_PLANES], dv[MAX_PLANES], gv;
    int nsv = 0, ndv = 0, have_grid = 0;
    PyObject *result = NULL;
    int borders[MAX_PLANES];
    if (np < 1 || np > MAX_PLANES || PyTuple_GET_SIZE(dsts) != np || PyTuple_GET_SIZE(bords) != np) {
        PyErr_Format(PyExc_ValueError, "need 1 to %d source planes and as many destinations and borders", MAX_PLANES);
        goto done;
    }
    for (Py_ssize_t p = 0; p < np; p++) {
        if (get_plane(PyTuple_GET_ITEM(srcs, p), &sv[p], 0, "a source plane") < 0) goto done;
        nsv++;
        if (get_plane(PyTuple_GET_ITEM(dsts, p), &dv[p], 1, "a destination plane") < 0) goto done;
        ndv++;
        long b = PyLong_AsLong(PyTuple_GET_ITEM(bords, p));
        if (b == -1 && PyErr_Occurred()) goto done;
        borders[p] = (int)(b < 0 ? 0 : (b > 255 ? 255 : b));
        if (sv[p].shape[0] != sv[0].shape[0] || sv[p].shape[1] != sv[0].shape[1] ||
            dv[p].shape[0] != dv[0].shape[0] || dv[p].shape[1] != dv[0].shape[1]) {
            PyErr_SetString(PyExc_ValueError, "all source planes (and all destination planes) must have one shape");
            goto done;
        }
    }
    if (PyObject_GetBuffer(grid_obj, &gv, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) goto done;
    have_grid = 1;
    if (gv.ndim != 3 || gv.shape[2] != 2 || gv.itemsize != 4 || (gv.format && strcmp(gv.format, "f") != 0)) {
        PyErr_SetString(PyExc_ValueError, "grid must be a C-contiguous float32 array (Hc, Wc, 2)");
        goto done;
    }
    if (sv[0].shape[0] < 1 || sv[0].shape[1] < 1 || sv[0].shape[0] > PLANE_MAX || sv[0].shape[1] > PLANE_MAX ||
        dv[0].shape[0] > PLANE_MAX || dv[0].shape[1] > PLANE_MAX || gv.shape[0] > PLANE_MAX ||
        gv.shape[1] > PLANE_MAX) {
        PyErr_Format(PyExc_ValueError, "planes and grid must be 1 to %d px on a side (sources non-empty)", PLANE_MAX);
        goto done;
    }
    if (spacing > PLANE_MAX) {
        PyErr_Format(PyExc_ValueError, "spacing must be <= %d, got %d", PLANE_MAX, spacing);
        goto done;
    }
    int hs = (int)sv[0].shape[0], ws = (int)sv[0].shape[1], h = (int)dv[0].shape[0], w = (int)dv[0].shape[1];
    int hc = (int)gv.shape[0], wc = (int)gv.shape[1];
    if (hc < 2 || wc < 2 || (double)(wc - 1) * spacing < w - 0.5 || (double)(hc - 1) * spacing < h - 0.5) {
        PyErr_Format(PyExc_ValueError, "grid %dx%d at spacing %d does not cover a %dx%d output", wc, hc, spacing, w, h);
        goto done;
    }
    float *row = (float *)malloc(sizeof(float) * (2 * (size_t)wc + (size_t)spacing + 2 * (size_t)w + 16));
    if (!row) {
        PyErr_NoMemory();
        goto done;
    }
    SrcPlane s[MAX_PLANES];
    DstPlane d[MAX_PLANES];
    for (Py_ssize_t p = 0; p < np; p++) {
        s[p].data = (const uint8_t *)sv[p].buf;
        s[p].stride = sv[p].strides[0];
        d[p].data = (uint8_t *)dv[p].buf;
        d[p].stride = dv[p].strides[0];
    }
    float *tk = row + 2 * (size_t)wc, *uu = tk + spacing, *vv = uu + w;
    for (int k = 0; k < spacing; k++) tk[k] = ((float)k + 0.5f) / (float)spacing;
    int vector = use_avx2() && ws >= 4 && hs >= 2 && ws < 32768 && hs < 32768 && simd;
    for (Py_ssize_t p = 0; p < np; p++) vector = vector && s[p].stride < 32768;
    Py_BEGIN_ALLOW_THREADS;
#ifdef HAVE_AVX2_PATH
    if (vector)
        warp_avx2(s, d, (int)np, ws, hs, w, h, (const float *)gv.buf, wc, hc, spacing, borders, row, tk, uu, vv);
    else
#endif
        warp_scalar(s, d, (int)np, ws, hs, w, h, (const float *)gv.buf, wc, hc, spacing, borders, row, tk, uu, vv);
    Py_END_ALLOW_THREADS;
    (void)vector;
    free(row);
    result = Py_None;
    Py_INCREF(result);
done:
    for (int p = 0; p < nsv; p++) PyBuffer_Release(&sv[p]);
    for (int p = 0; p < ndv; p++) PyBuffer_Release(&dv[p]);
    if (have_grid) PyBuffer_Release(&gv);
    Py_DECREF(srcs);
    Py_DECREF(dsts);
    Py_DECREF(bords);
    return result;
}

static PyObject *kernel_isa(PyObject *self, PyObject *unused) {
    (void)self;
    (void)unused;
    return PyUnicode_FromString(use_avx2() ? "avx2" : "scalar");
}

static PyMethodDef methods[] = {
    {"isa", kernel_isa, METH_NOARGS, "isa(): the instruction set warp() uses here (avx2 or scalar)."},
    {"warp", kernel_warp, METH_VARARGS,
     "warp(srcs, dsts, grid, spacing, borders): warp 8-bit planes by a coarse map (see the module source)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_kernel",
    .m_doc = "The stabilizing warp of 8-bit planes from a coarse map (C).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }
