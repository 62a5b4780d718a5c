/* The default triangulation's per-point arithmetic in C: triangulate/kernels.py loads it, and falls back to the
 * numpy kernels of triangulate/planar.py when it was not built.
 *
 * It computes what planar.py computes, in blocks of BLOCK points whose loops the compiler vectorises:
 * - linear(): undistortion (the same start, Newton step and stopping test, the test taken per block and camera
 *   rather than per chunk), the first-order pixel metric, the weighted DLT normal equations solved by cofactors,
 *   and every observation's pixel error at the DLT point;
 * - refine(): Gauss-Newton steps of the points on chosen observations.
 * Each block's values stay in the cache from one step to the next, where numpy writes and reads every
 * intermediate row of a chunk: that, and 4-wide vectors where the CPU has AVX2, is the speed-up.
 *
 * Results agree with the numpy kernels to round-off (tests/triangulate/test_kernels.py). They are the same bit for
 * bit from run to run and on every x86-64 CPU: no fused multiply-add (-ffp-contract=off), no reassociation, and
 * every lane computes its own point, so the AVX2 and the baseline builds of a loop round alike.
 *
 * Camera parameters arrive packed, RIG doubles per camera (triangulate/kernels.py, _pack):
 *   Ki00 Ki01 Ki02 Ki10 Ki11 Ki12 | K00 K01 K10 K11 | k1 k2 p1 p2 k3 (3 k1^2 - k2) | R (row-major 3x3) | t (3)
 * Outputs are C-contiguous: (C, n) rows, (3, C, n) metric, (3, n) points. The GIL is released while computing.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define RIG 28
#define BLOCK 256
#define NEWTON_STEPS 20     /* capture/cameras/distortion.py: _NEWTON_STEPS, _TOLERANCE, _QUADRATIC_STOP */
#define TOLERANCE 1e-14
#define QUADRATIC_STOP 1e-7
#define DEGENERATE 1e-12    /* triangulate/dlt.py: _DEGENERATE */

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define VECTOR __attribute__((target_clones("avx2", "default")))
#else
#define VECTOR
#endif

typedef Py_ssize_t idx;

/* A call's block rows, on the heap (~50 KB: more than a small thread's stack holds). */
typedef struct {
    double u[BLOCK], v[BLOCK], ja[BLOCK], jb[BLOCK], jd[BLOCK], ok[BLOCK], cnt[BLOCK], xd[BLOCK], yd[BLOCK];
    double steps[BLOCK], D0[BLOCK], D1[BLOCK], D2[BLOCK], ones[BLOCK], T[9][BLOCK];
} Work;

/* One camera's block: pixels (u, v) -> undistorted normalised (x, y), the lens Jacobian (a, b, d) for the metric
 * and ok (1: finite). The Newton loop stops when the block's largest step passes the stopping test. */
VECTOR static void undistort_block(const double *restrict P, idx m, const double *restrict u,
                                   const double *restrict v, double *restrict x, double *restrict y,
                                   double *restrict ja, double *restrict jb, double *restrict jd,
                                   double *restrict ok, double *restrict xd, double *restrict yd,
                                   double *restrict steps)
{
    const double k1 = P[10], k2 = P[11], p1 = P[12], p2 = P[13], k3 = P[14], start2 = P[15];
    const int distorted = k1 != 0.0 || k2 != 0.0 || p1 != 0.0 || p2 != 0.0 || k3 != 0.0;
    for (idx i = 0; i < m; i++) {
        double a = P[0] * u[i] + P[1] * v[i] + P[2], b = P[3] * u[i] + P[4] * v[i] + P[5];
        double r2 = a * a + b * b, start = distorted ? (start2 * r2 - k1) * r2 + 1.0 : 1.0;
        xd[i] = a, yd[i] = b;
        x[i] = a * start, y[i] = b * start;
    }
    double previous = INFINITY;
    int converged = 0;                                       /* and the Jacobian taken at the last step's start */
    for (int k = 0; k < NEWTON_STEPS && distorted && !converged; k++) {
        for (idx i = 0; i < m; i++) {
            double X = x[i], Y = y[i];
            double r2 = X * X + Y * Y;
            double radial = ((k3 * r2 + k2) * r2 + k1) * r2 + 1.0;
            double dr = (6.0 * k3 * r2 + 4.0 * k2) * r2 + 2.0 * k1;
            double S = radial + 2.0 * p1 * Y + 2.0 * p2 * X;
            double a = (X * dr + 4.0 * p2) * X + S, d = (Y * dr + 4.0 * p1) * Y + S;
            double b = (Y * dr + 2.0 * p1) * X + 2.0 * p2 * Y;
            double ex = xd[i] - X * S - p2 * r2, ey = yd[i] - Y * S - p1 * r2;
            double inv = 1.0 / (a * d - b * b);
            double dx = (d * ex - b * ey) * inv, dy = (a * ey - b * ex) * inv;
            double ax = fabs(dx), ay = fabs(dy);
            x[i] = X + dx, y[i] = Y + dy;
            ja[i] = a, jb[i] = b, jd[i] = d;
            steps[i] = ax > ay ? ax : ay;
        }
        double step = 0.0;
        for (idx i = 0; i < m; i++)
            step = steps[i] > step ? steps[i] : step;    /* NaN skipped; an infinite step only delays the stop */
        converged = step < TOLERANCE || (step < QUADRATIC_STOP && step < 0.01 * previous);
        previous = step;
    }
    for (idx i = 0; i < m; i++) {
        double X = x[i], Y = y[i];
        if (!converged) {            /* no lens, or no convergence: the Jacobian at the result, as planar._metric */
            double r2 = X * X + Y * Y;
            double radial = ((k3 * r2 + k2) * r2 + k1) * r2 + 1.0;
            double dr = (6.0 * k3 * r2 + 4.0 * k2) * r2 + 2.0 * k1;
            double S = radial + 2.0 * p1 * Y + 2.0 * p2 * X;
            ja[i] = (X * dr + 4.0 * p2) * X + S, jd[i] = (Y * dr + 4.0 * p1) * Y + S;
            jb[i] = (Y * dr + 2.0 * p1) * X + 2.0 * p2 * Y;
        }
        ok[i] = (fabs(X) < INFINITY) & (fabs(Y) < INFINITY) ? 1.0 : 0.0;
    }
}

/* The block's lanes of A X = -r (upper triangle T[0..5], r = T[6..8]) solved by cofactors; NaN where singular or
 * where fewer than min_cameras observations count (cnt). */
VECTOR static void solve_block(idx m, double T[9][BLOCK], const double *restrict cnt, double min_cameras,
                               double *restrict X0, double *restrict X1, double *restrict X2)
{
    for (idx i = 0; i < m; i++) {
        double a = T[0][i], b = T[1][i], c = T[2][i], d = T[3][i], e = T[4][i], f = T[5][i];
        double c00 = d * f - e * e, c01 = c * e - b * f, c02 = b * e - c * d;
        double c11 = a * f - c * c, c12 = b * c - a * e, c22 = a * d - b * b;
        double det = a * c00 + b * c01 + c * c02;
        int good = (fabs(det) > fabs(a * d * f) * DEGENERATE) & (cnt[i] >= min_cameras);
        double inv = good ? -1.0 / det : NAN;
        double r0 = T[6][i], r1 = T[7][i], r2 = T[8][i];
        X0[i] = (c00 * r0 + c01 * r1 + c02 * r2) * inv;
        X1[i] = (c01 * r0 + c11 * r1 + c12 * r2) * inv;
        X2[i] = (c02 * r0 + c12 * r1 + c22 * r2) * inv;
    }
}

typedef struct {
    idx C, n;
    const double *rig;
    const char *xy, *score;          /* score: NULL for ones */
    idx xy_s0, xy_s1, xy_s2, score_s0, score_s1;   /* byte strides */
    double *x, *y, *w, *M, *X, *err;
    unsigned char *seen;
    double min_cameras;
} Linear;

/* One camera's block after undistortion: mask the unusable observations (weight 0, x = y = 0, the lens Jacobian
 * of x = y = 0), write the observations and the metric M = W^T W (W = K[:2, :2] J), and add the camera's terms of
 * the DLT normal equations to T and its count to cnt. */
VECTOR static void observe_block(const double *restrict P, idx m, const double *restrict score,
                                 const double *restrict ok, const double *restrict ja, const double *restrict jb,
                                 const double *restrict jd, double *restrict x, double *restrict y,
                                 double *restrict w, double *restrict m0, double *restrict m1, double *restrict m2,
                                 double T[restrict 9][BLOCK], double *restrict cnt)
{
    const double K0 = P[6], K1 = P[7], K2 = P[8], K3 = P[9];
    const double R0 = P[16], R1 = P[17], R2 = P[18], R3 = P[19], R4 = P[20], R5 = P[21], R6 = P[22], R7 = P[23],
                 R8 = P[24], t0 = P[25], t1 = P[26], t2 = P[27];
    for (idx i = 0; i < m; i++) {
        double wt = score[i] > 0.0 ? score[i] : 0.0;          /* a NaN score is not > 0 */
        wt = ok[i] != 0.0 ? wt : 0.0;
        double X = wt > 0.0 ? x[i] : 0.0, Y = wt > 0.0 ? y[i] : 0.0;
        double a = wt > 0.0 ? ja[i] : 1.0, b = wt > 0.0 ? jb[i] : 0.0, d = wt > 0.0 ? jd[i] : 1.0;
        double w00 = K0 * a + K1 * b, w01 = K0 * b + K1 * d, w10 = K2 * a + K3 * b, w11 = K2 * b + K3 * d;
        x[i] = X, y[i] = Y, w[i] = wt;
        m0[i] = w00 * w00 + w10 * w10, m1[i] = w00 * w01 + w10 * w11, m2[i] = w01 * w01 + w11 * w11;
        double w2 = wt * wt;
        double u0 = X * R6 - R0, u1 = X * R7 - R1, u2 = X * R8 - R2, u3 = X * t2 - t0;
        double v0 = Y * R6 - R3, v1 = Y * R7 - R4, v2 = Y * R8 - R5, v3 = Y * t2 - t1;
        T[0][i] += w2 * (u0 * u0 + v0 * v0);
        T[1][i] += w2 * (u0 * u1 + v0 * v1);
        T[2][i] += w2 * (u0 * u2 + v0 * v2);
        T[3][i] += w2 * (u1 * u1 + v1 * v1);
        T[4][i] += w2 * (u1 * u2 + v1 * v2);
        T[5][i] += w2 * (u2 * u2 + v2 * v2);
        T[6][i] += w2 * (u0 * u3 + v0 * v3);
        T[7][i] += w2 * (u1 * u3 + v1 * v3);
        T[8][i] += w2 * (u2 * u3 + v2 * v3);
        cnt[i] += wt > 0.0 ? 1.0 : 0.0;
    }
}

/* One camera's pixel errors of the block's points X0..X2 (NaN behind the camera or for a NaN point). */
VECTOR static void errors_block(const double *restrict P, idx m, const double *restrict X0,
                                const double *restrict X1, const double *restrict X2, const double *restrict x,
                                const double *restrict y, const double *restrict m0, const double *restrict m1,
                                const double *restrict m2, double *restrict err)
{
    const double R0 = P[16], R1 = P[17], R2 = P[18], R3 = P[19], R4 = P[20], R5 = P[21], R6 = P[22], R7 = P[23],
                 R8 = P[24], t0 = P[25], t1 = P[26], t2 = P[27];
    for (idx i = 0; i < m; i++) {
        double z = R6 * X0[i] + R7 * X1[i] + R8 * X2[i] + t2;
        double iz = z > 0.0 ? 1.0 / z : NAN;
        double pa = (R0 * X0[i] + R1 * X1[i] + R2 * X2[i] + t0) * iz;
        double pb = (R3 * X0[i] + R4 * X1[i] + R5 * X2[i] + t1) * iz;
        double dx = pa - x[i], dy = pb - y[i];
        err[i] = sqrt(dx * (m0[i] * dx + m1[i] * dy) + dy * (m1[i] * dx + m2[i] * dy));
    }
}

VECTOR static void linear_run(const Linear *L, Work *W)
{
    const idx C = L->C, n = L->n, plane = C * n;
    double *u = W->u, *v = W->v, *ja = W->ja, *jb = W->jb, *jd = W->jd, *ok = W->ok, *cnt = W->cnt;
    double (*T)[BLOCK] = W->T;
    for (idx s = 0; s < n; s += BLOCK) {
        const idx m = n - s < BLOCK ? n - s : BLOCK;
        memset(W->T, 0, sizeof W->T);
        memset(W->cnt, 0, sizeof W->cnt);
        for (idx c = 0; c < C; c++) {
            const double *P = L->rig + c * RIG;
            const idx o = c * n + s;
            const char *px = L->xy + c * L->xy_s0 + s * L->xy_s1;
            for (idx i = 0; i < m; i++) {
                u[i] = *(const double *)(px + i * L->xy_s1);
                v[i] = *(const double *)(px + i * L->xy_s1 + L->xy_s2);
            }
            undistort_block(P, m, u, v, L->x + o, L->y + o, ja, jb, jd, ok, W->xd, W->yd, W->steps);
            if (L->score) {
                const char *ps = L->score + c * L->score_s0 + s * L->score_s1;
                for (idx i = 0; i < m; i++)
                    u[i] = *(const double *)(ps + i * L->score_s1);
            } else {
                for (idx i = 0; i < m; i++)
                    u[i] = 1.0;
            }
            observe_block(P, m, u, ok, ja, jb, jd, L->x + o, L->y + o, L->w + o, L->M + o, L->M + plane + o,
                          L->M + 2 * plane + o, T, cnt);
            for (idx i = 0; i < m; i++)
                L->seen[o + i] = L->w[o + i] > 0.0;
        }
        double *X0 = L->X + s, *X1 = L->X + n + s, *X2 = L->X + 2 * n + s;
        solve_block(m, T, cnt, L->min_cameras, X0, X1, X2);
        for (idx c = 0; c < C; c++) {
            const idx o = c * n + s;
            errors_block(L->rig + c * RIG, m, X0, X1, X2, L->x + o, L->y + o, L->M + o, L->M + plane + o,
                         L->M + 2 * plane + o, L->err + o);
        }
    }
}

typedef struct {
    idx C, n;
    const double *rig, *x, *y, *w, *M;
    const unsigned char *used;
    double *X;
    int iterations;
    double min_cameras;
} Refine;

/* One camera's terms of the Gauss-Newton normal equations of the block's points X0..X2, added to T (upper triangle
 * of the normal matrix, then the gradient): the observations used, in front of the camera, with a finite error. */
VECTOR static void gauss_newton_block(const double *restrict P, idx m, const double *restrict X0,
                                      const double *restrict X1, const double *restrict X2, const double *restrict x,
                                      const double *restrict y, const double *restrict w, const double *restrict m0,
                                      const double *restrict m1, const double *restrict m2,
                                      const unsigned char *restrict used, double T[restrict 9][BLOCK])
{
    const double R0 = P[16], R1 = P[17], R2 = P[18], R3 = P[19], R4 = P[20], R5 = P[21], R6 = P[22], R7 = P[23],
                 R8 = P[24], t0 = P[25], t1 = P[26], t2 = P[27];
    for (idx i = 0; i < m; i++) {
        double z = R6 * X0[i] + R7 * X1[i] + R8 * X2[i] + t2;
        double iz = 1.0 / z;
        double pa = (R0 * X0[i] + R1 * X1[i] + R2 * X2[i] + t0) * iz;
        double pb = (R3 * X0[i] + R4 * X1[i] + R5 * X2[i] + t1) * iz;
        double dx = pa - x[i], dy = pb - y[i];
        double md0 = m0[i] * dx + m1[i] * dy, md1 = m1[i] * dx + m2[i] * dy;
        double e2 = dx * md0 + dy * md1;
        double wt = used[i] ? w[i] * w[i] * iz : 0.0;                /* weight^2 / z */
        wt = z > 0.0 && fabs(e2) < INFINITY ? wt : 0.0;
        pa = wt != 0.0 ? pa : 0.0, pb = wt != 0.0 ? pb : 0.0;
        md0 = wt != 0.0 ? md0 : 0.0, md1 = wt != 0.0 ? md1 : 0.0, iz = wt != 0.0 ? iz : 0.0;
        /* d(pa, pb)/dX = (R0 - pa R2, R1 - pb R2) / z: one 1/z in wt, the other in h */
        double j00 = R0 - pa * R6, j01 = R1 - pa * R7, j02 = R2 - pa * R8;
        double j10 = R3 - pb * R6, j11 = R4 - pb * R7, j12 = R5 - pb * R8;
        double h = wt * iz;
        double q00 = h * (m0[i] * j00 + m1[i] * j10), q01 = h * (m0[i] * j01 + m1[i] * j11);
        double q02 = h * (m0[i] * j02 + m1[i] * j12);
        double q10 = h * (m1[i] * j00 + m2[i] * j10), q11 = h * (m1[i] * j01 + m2[i] * j11);
        double q12 = h * (m1[i] * j02 + m2[i] * j12);
        T[0][i] += j00 * q00 + j10 * q10;
        T[1][i] += j00 * q01 + j10 * q11;
        T[2][i] += j00 * q02 + j10 * q12;
        T[3][i] += j01 * q01 + j11 * q11;
        T[4][i] += j01 * q02 + j11 * q12;
        T[5][i] += j02 * q02 + j12 * q12;
        T[6][i] += wt * (j00 * md0 + j10 * md1);
        T[7][i] += wt * (j01 * md0 + j11 * md1);
        T[8][i] += wt * (j02 * md0 + j12 * md1);
    }
}

/* X0..X2 += D0..D2 where finite (a singular system leaves the point). */
VECTOR static void step_block(idx m, const double *restrict D0, const double *restrict D1, const double *restrict D2,
                              double *restrict X0, double *restrict X1, double *restrict X2)
{
    for (idx i = 0; i < m; i++) {                           /* each finite component, as planar.py */
        X0[i] += fabs(D0[i]) < INFINITY ? D0[i] : 0.0;
        X1[i] += fabs(D1[i]) < INFINITY ? D1[i] : 0.0;
        X2[i] += fabs(D2[i]) < INFINITY ? D2[i] : 0.0;
    }
}

VECTOR static void refine_run(const Refine *P, Work *W)
{
    const idx C = P->C, n = P->n, plane = C * n;
    double *cnt = W->cnt, *D0 = W->D0, *D1 = W->D1, *D2 = W->D2, *ones = W->ones;
    double (*T)[BLOCK] = W->T;
    for (idx i = 0; i < BLOCK; i++)
        ones[i] = 1.0;
    for (idx s = 0; s < n; s += BLOCK) {
        const idx m = n - s < BLOCK ? n - s : BLOCK;
        double *X0 = P->X + s, *X1 = P->X + n + s, *X2 = P->X + 2 * n + s;
        memset(W->cnt, 0, sizeof W->cnt);
        for (idx c = 0; c < C; c++) {
            const unsigned char *uo = P->used + c * n + s;
            for (idx i = 0; i < m; i++)
                cnt[i] += uo[i] ? 1.0 : 0.0;
        }
        for (int it = 0; it < P->iterations; it++) {
            memset(W->T, 0, sizeof W->T);
            for (idx c = 0; c < C; c++) {
                const idx o = c * n + s;
                gauss_newton_block(P->rig + c * RIG, m, X0, X1, X2, P->x + o, P->y + o, P->w + o, P->M + o,
                                   P->M + plane + o, P->M + 2 * plane + o, P->used + o, T);
            }
            solve_block(m, T, ones, 0.0, D0, D1, D2);
            step_block(m, D0, D1, D2, X0, X1, X2);
        }
        for (idx i = 0; i < m; i++) {
            int keep = (cnt[i] >= P->min_cameras) & (fabs(X0[i]) < INFINITY) & (fabs(X1[i]) < INFINITY) &
                       (fabs(X2[i]) < INFINITY);
            X0[i] = keep ? X0[i] : NAN, X1[i] = keep ? X1[i] : NAN, X2[i] = keep ? X2[i] : NAN;
        }
    }
}

/* A C-contiguous buffer of `count` items of format `format` ("d": float64, "?": bool), writable when asked. */
static int take(PyObject *obj, Py_buffer *b, idx count, const char *format, int writable, const char *name)
{
    const idx size = format[0] == 'd' ? 8 : 1;
    if (PyObject_GetBuffer(obj, b, (writable ? PyBUF_CONTIG : PyBUF_CONTIG_RO) | PyBUF_FORMAT) < 0)
        return 0;
    if (b->len != count * size || b->itemsize != size || !b->format || strcmp(b->format, format) != 0) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes of format '%s', expected %zd of '%s'", name, b->len,
                     b->format ? b->format : "B", count * size, format);
        PyBuffer_Release(b);
        b->obj = NULL;
        return 0;
    }
    return 1;
}

/* The bytes a buffer spans, [lo, hi), whatever its strides. */
static void extent(const Py_buffer *b, const char **lo, const char **hi)
{
    const char *p = b->buf;
    idx down = 0, up = b->len > 0 ? b->itemsize : 0;
    if (!b->strides)
        up = b->len;
    for (int k = 0; b->strides && k < b->ndim; k++) {
        idx span = (b->shape[k] - 1) * b->strides[k];
        if (b->shape[k] == 0) {
            down = up = 0;
            break;
        }
        if (span < 0)
            down += span;
        else
            up += span;
    }
    *lo = p + down, *hi = p + up;
}

/* 1 if one of the buffers `out_from`.. (outputs) shares memory with any other buffer: refused, since the
 * kernel reads its inputs after writing its outputs. */
static int overlap(const Py_buffer *b, int count, int out_from)
{
    for (int i = out_from; i < count; i++)
        for (int j = 0; j < count; j++) {
            const char *lo1, *hi1, *lo2, *hi2;
            if (i == j || !b[i].obj || !b[j].obj)
                continue;
            extent(&b[i], &lo1, &hi1);
            extent(&b[j], &lo2, &hi2);
            if (lo1 < hi2 && lo2 < hi1) {
                PyErr_SetString(PyExc_ValueError, "output buffers must not share memory with another argument");
                return 1;
            }
        }
    return 0;
}

/* C and n small enough that every buffer's byte count is representable. */
static int sizes_ok(idx C, idx n, const char *name)
{
    if (C < 1 || n < 0 || C > PY_SSIZE_T_MAX / (8 * RIG) || (n > 0 && C > PY_SSIZE_T_MAX / 24 / n)) {
        PyErr_Format(PyExc_ValueError, "%s: need 1 <= C and 0 <= n, and C x n within memory", name);
        return 0;
    }
    return 1;
}

/* A strided buffer of doubles with the given shape (ndim 2 or 3). */
static int take_strided(PyObject *obj, Py_buffer *b, int ndim, const idx *shape, const char *name)
{
    if (PyObject_GetBuffer(obj, b, PyBUF_RECORDS_RO) < 0)
        return 0;
    int ok = b->ndim == ndim && b->itemsize == 8 && b->format && strcmp(b->format, "d") == 0;
    for (int k = 0; ok && k < ndim; k++)
        ok = b->shape[k] == shape[k];
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s: expected a float64 array of %d dimensions matching the cameras", name,
                     ndim);
        PyBuffer_Release(b);
        b->obj = NULL;
        return 0;
    }
    return 1;
}

static void release(Py_buffer *b, int count)
{
    for (int k = 0; k < count; k++)
        if (b[k].obj)
            PyBuffer_Release(&b[k]);
}

static void linear_task(const void *task, Work *W) { linear_run(task, W); }
static void refine_task(const void *task, Work *W) { refine_run(task, W); }

/* Run a task on a fresh Work with the GIL released; 0 (MemoryError set) if there is no memory for it. */
static int without_gil(void (*run)(const void *, Work *), const void *task)
{
    Work *W = PyMem_RawMalloc(sizeof(Work));
    if (W == NULL) {
        PyErr_NoMemory();
        return 0;
    }
    Py_BEGIN_ALLOW_THREADS
    run(task, W);
    Py_END_ALLOW_THREADS
    PyMem_RawFree(W);
    return 1;
}

static PyObject *k_linear(PyObject *self, PyObject *args)
{
    PyObject *o_rig, *o_xy, *o_score, *o_x, *o_y, *o_w, *o_M, *o_seen, *o_X, *o_err;
    idx C, n;
    int min_cameras;
    if (!PyArg_ParseTuple(args, "nnOOOOOOOOOOi", &C, &n, &o_rig, &o_xy, &o_score, &o_x, &o_y, &o_w, &o_M, &o_seen,
                          &o_X, &o_err, &min_cameras))
        return NULL;
    if (!sizes_ok(C, n, "linear"))
        return NULL;
    Py_buffer b[10];
    memset(b, 0, sizeof b);
    const idx xy_shape[3] = {C, n, 2}, score_shape[2] = {C, n};
    int ok = take(o_rig, &b[0], C * RIG, "d", 0, "rig") && take_strided(o_xy, &b[1], 3, xy_shape, "xy") &&
             (o_score == Py_None || take_strided(o_score, &b[2], 2, score_shape, "score")) &&
             take(o_x, &b[3], C * n, "d", 1, "x") && take(o_y, &b[4], C * n, "d", 1, "y") &&
             take(o_w, &b[5], C * n, "d", 1, "w") && take(o_M, &b[6], 3 * C * n, "d", 1, "M") &&
             take(o_seen, &b[7], C * n, "?", 1, "seen") && take(o_X, &b[8], 3 * n, "d", 1, "X") &&
             take(o_err, &b[9], C * n, "d", 1, "err") && !overlap(b, 10, 3);
    if (ok) {
        Linear L = {C, n, b[0].buf, b[1].buf, o_score == Py_None ? NULL : b[2].buf,
                    b[1].strides[0], b[1].strides[1], b[1].strides[2],
                    o_score == Py_None ? 0 : b[2].strides[0], o_score == Py_None ? 0 : b[2].strides[1],
                    b[3].buf, b[4].buf, b[5].buf, b[6].buf, b[8].buf, b[9].buf, b[7].buf, (double)min_cameras};
        ok = without_gil(linear_task, &L);
    }
    release(b, 10);
    return ok ? Py_NewRef(Py_None) : NULL;
}

static PyObject *k_refine(PyObject *self, PyObject *args)
{
    PyObject *o_rig, *o_x, *o_y, *o_w, *o_M, *o_used, *o_X;
    idx C, n;
    int iterations, min_cameras;
    if (!PyArg_ParseTuple(args, "nnOOOOOOOii", &C, &n, &o_rig, &o_x, &o_y, &o_w, &o_M, &o_used, &o_X, &iterations,
                          &min_cameras))
        return NULL;
    if (!sizes_ok(C, n, "refine"))
        return NULL;
    if (iterations < 0) {
        PyErr_SetString(PyExc_ValueError, "refine: iterations >= 0");
        return NULL;
    }
    Py_buffer b[7];
    memset(b, 0, sizeof b);
    int ok = take(o_rig, &b[0], C * RIG, "d", 0, "rig") && take(o_x, &b[1], C * n, "d", 0, "x") &&
             take(o_y, &b[2], C * n, "d", 0, "y") && take(o_w, &b[3], C * n, "d", 0, "w") &&
             take(o_M, &b[4], 3 * C * n, "d", 0, "M") && take(o_used, &b[5], C * n, "?", 0, "used") &&
             take(o_X, &b[6], 3 * n, "d", 1, "X") && !overlap(b, 7, 6);
    if (ok) {
        Refine P = {C, n, b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf, b[5].buf, b[6].buf, iterations,
                    (double)min_cameras};
        ok = without_gil(refine_task, &P);
    }
    release(b, 7);
    return ok ? Py_NewRef(Py_None) : NULL;
}

static PyMethodDef methods[] = {
    {"linear", k_linear, METH_VARARGS,
     "linear(C, n, rig, xy, score | None, x, y, w, M, seen, X, err, min_cameras): the observations, the DLT "
     "points and their pixel errors, written into the given arrays"},
    {"refine", k_refine, METH_VARARGS,
     "refine(C, n, rig, x, y, w, M, used, X, iterations, min_cameras): Gauss-Newton steps of X (3, n), in place"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "The default triangulation's kernels in C",
                                    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
