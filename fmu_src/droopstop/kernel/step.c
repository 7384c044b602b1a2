/* The compiled communication step of droopstop (issue 15): one call per event-free communication
 * step of a Newmark method, in place of droopstop.rotor.RotorRun.advance's reference path.
 *
 * For a phase with coordinates x (n), physical DOFs w = o + T x (N), the inputs held over the
 * step and the state z0 = [x, v, a] (3n):
 *
 *   held load (when the plan has one)   f = -(Omega^2 - Omega_q^2) K_G w + S_dr^T F_z'(w, w')
 *       F_z' = 1/2 rho c U^2 (C_L cos phi + C_D sin phi)         (droopstop.aero.BladeAero.load)
 *       g = T^T f,   a0 = M^-1 (f_c + g - C v - K x)             (the acceleration of the new load)
 *   m internal Newmark steps            z_k = A z_{k-1} + c + B g   (NewmarkSolver._operator), as
 *       a_k = A_a z_{k-1} + c_a + B_a g (the acceleration rows), v_k = v_{k-1} + h/2 (a_{k-1} + a_k),
 *       x_k = x_{k-1} + h v_{k-1} + h^2/4 (a_{k-1} + a_k)
 *       per event: its gap E x_k + off + load_row . f and rate E v_k after every step, scanned as
 *       droopstop.events.first_hit (sign change, inside-the-stop rule, cubic Hermite dip); any
 *       possible event -> 0
 *       dissipation sum_k |Lt (v_{k-1} + v_k) / 2|^2 (Lt = sqrt(h) L^T, C = L L^T), external work
 *       g . (x_m - x_0)
 *   outputs of z_m                      L [x, v] + off and the quadratic forms (ImpactSystem.outputs)
 *
 * On a turning rotor the steps are taken one by one: the plan is the one-step operator of
 * (phase, h), which a new rotor-speed level rebuilds in microseconds, where the reference's stacked
 * m-step operator (powers of A) costs a fraction of a millisecond per level.  On a parked rotor,
 * whose configuration lasts, the plan carries that stacked operator (W below) and the m steps are
 * one product, the reference's own arithmetic.
 *
 * ds_step returns how many of the m steps it took before the first that may hold an event (all m:
 * the outputs too); the caller takes that step with the reference's event location.  The location
 * itself (ds_first_event) and the reference's event-free blocks (ds_block) are compiled below, on
 * the reference's own numbers.  Plain C99 (with GCC's or clang's vector extensions for the lane
 * routines where the compiler has them, their scalar form otherwise), no Python headers: loaded
 * with ctypes (droopstop.kernel).
 * The arithmetic is the reference's, in another order: results agree to round-off, amplified by
 * the impacts as any other change of order is (tests/test_kernel.py measures it).
 */
#include <complex.h>
#include <math.h>
#include <string.h>

#define DS_KERNEL_VERSION 16

typedef struct {
    /* sizes */
    int n, N, ns, n_ev, n_lt, nl, ng;
    int has_load;  /* a held load acts (aerodynamics and/or the rest of K_G) */
    int has_aero;
    int has_minv;  /* M is not the identity: a0 = Minv rhs */
    int stop_kind; /* 0 no stop (free), 1 penalty spring, 2 reaction from the equations */
    double h;
    /* phase */
    const double *fc;   /* n: constant generalised load */
    const double *C;    /* n x n */
    const double *K;    /* n x n */
    const double *Minv; /* n x n or NULL */
    const double *T;    /* N x na: T, its columns padded to an even count (lanes_sum1) */
    const double *o;    /* N */
    /* held load: rest of the centrifugal stiffness */
    const double *KGT;  /* n x ld_N: K_G T, transposed (lanes_dot4) */
    const double *KGo;  /* N: K_G o */
    /* aerodynamics */
    const double *ST;   /* n x ld_ns: S T (displacement rows at the stations, in x), transposed */
    const double *S1T;  /* n x ld_ns: S1 T, transposed */
    const double *S1o;  /* ns */
    const double *STdr; /* ns x ld_N: the stations' load rows (N x ns), transposed */
    const double *radii, *twist_shape; /* ns */
    double q_factor, twist, lift_slope, cd0, drag_rise, sin_stall, sin_hi, plate_normal;
    /* one Newmark step of size h: z1 = A z0 + c + B g; of A its acceleration rows only (the other
     * rows are the Newmark updates), transposed for lanes_dot4 */
    const double *At;   /* 3n x na: At[j na + i] = A[2n + i][j] (i < n), zero in the pad column */
    const double *c;    /* 3n */
    const double *B;    /* 3n x n */
    const double *LtT;  /* n x nq: the damping roots sqrt(h) L^T (n_lt x n, C = L L^T), transposed */
    int na, nq;         /* n and n_lt, rounded up to even (the lanes' pairs) */
    /* or the stacked operator of m steps (NewmarkSolver._block_ops and _held_rows): y = W z0 + w + H g
     * stacks per event its gaps then its rates at the states 0..m (2 (m + 1) n_ev rows), the
     * damping roots of every step (n_u rows), then z_m (3n rows); W NULL: the steps one by one */
    const double *W;    /* r x 3n */
    const double *w;    /* r */
    const double *H;    /* r x n */
    int m, r, n_u;
    /* events */
    const double *E;    /* n_ev x n: gap rows */
    const double *eoff; /* n_ev: gap offsets */
    const int *falling, *inside, *loaded; /* n_ev */
    const double *lrow; /* n_ev x N: the load rows of loaded gaps */
    /* outputs */
    const double *L;    /* 2n x ld_L: the (nl + 2n) x 2n rows of the parked rotor (ImpactSystem.static_output_ops), transposed */
    const double *off;  /* nl */
    double oKo, stop_angle, K_beta;
    const double *reaction_load; /* N or NULL */
    /* what the level's rotor speed adds to the outputs (G NULL: nothing, a parked rotor): w2 =
     * Omega_q^2 times G = T^T K_G T (n x n) in the elastic energy's quadratic form, g = T^T K_G o (n)
     * in its linear row, oGo = o . K_G o in its constant; and the stop moment from the equations
     * (stop_kind 2) as the level's own row rrow (n) and offset roff */
    const double *G, *g, *rrow; /* G: n x na, transposed (lanes_dot4) */
    double w2, oGo, roff;
    int ld_N, ld_ns, ld_L; /* N, ns and nl + 2n rounded up to even: the transposed rows' strides */
} ds_plan;

int ds_kernel_version(void) { return DS_KERNEL_VERSION; }

/* four partial sums: the additions of one sum do not wait on each other (a single accumulator
 * is bound by the latency of the add, about 3x slower here) */
static inline double dot(const double *a, const double *b, int n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; i++) s0 += a[i] * b[i];
    return (s0 + s1) + (s2 + s3);
}

/* Sums of several rows at once, each lane of a 2-lane register one row, so that a loop step
 * serves two or four rows and the per-row setup, remainder and reduction of dot are paid once per
 * block.  Each lane makes exactly the operations of the scalar routine it replaces, in its order
 * (no contraction, -ffp-contract=off): the same sums to the bit.
 *
 * lanes_dot4: y[i] = dot(row i, z, len) + add[i] (add NULL: no addition) for rows i < rows, from Rt
 * (len x ld: Rt[j ld + i] = row i's entry j, ld even >= rows, the pad lane's entries finite): dot's
 * four partial sums s0..s3 (s_{j mod 4}, the remainder into s0) and its (s0 + s1) + (s2 + s3).  y may
 * be add (in place). */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(DS_SCALAR) /* (-DDS_SCALAR: the scalar form) */
typedef double ds_v2 __attribute__((vector_size(16)));
typedef double ds_v2u __attribute__((vector_size(16), aligned(8), may_alias)); /* (loads at any 8-byte address) */
#define LD2(p) (*(const ds_v2u *)(p))
#define DS_INLINE static inline __attribute__((always_inline))

DS_INLINE void put_rows(double *y, const double *add, int i, int rows, ds_v2 t)
{
    if (add) { /* (dot + add, which is add + dot: IEEE addition commutes) */
        y[i] = t[0] + add[i];
        if (i + 1 < rows) y[i + 1] = t[1] + add[i + 1];
    } else {
        y[i] = t[0];
        if (i + 1 < rows) y[i + 1] = t[1];
    }
}

DS_INLINE void lanes_dot4(const double *Rt, int ld, int rows, const double *z, int len, const double *add, double *y)
{
    const ds_v2 zero = {0.0, 0.0};
    int i = 0;
    for (; i + 2 < rows; i += 4) { /* four rows: two pairs */
        ds_v2 a0 = zero, a1 = zero, a2 = zero, a3 = zero, b0 = zero, b1 = zero, b2 = zero, b3 = zero;
        const double *r = Rt + i;
        int j = 0;
        for (; j + 4 <= len; j += 4, r += 4 * (long)ld) {
            ds_v2 z0 = {z[j], z[j]}, z1 = {z[j + 1], z[j + 1]}, z2 = {z[j + 2], z[j + 2]}, z3 = {z[j + 3], z[j + 3]};
            a0 += LD2(r) * z0;
            b0 += LD2(r + 2) * z0;
            a1 += LD2(r + ld) * z1;
            b1 += LD2(r + ld + 2) * z1;
            a2 += LD2(r + 2 * (long)ld) * z2;
            b2 += LD2(r + 2 * (long)ld + 2) * z2;
            a3 += LD2(r + 3 * (long)ld) * z3;
            b3 += LD2(r + 3 * (long)ld + 2) * z3;
        }
        for (; j < len; j++, r += ld) {
            ds_v2 zj = {z[j], z[j]};
            a0 += LD2(r) * zj;
            b0 += LD2(r + 2) * zj;
        }
        put_rows(y, add, i, rows, (a0 + a1) + (a2 + a3));
        put_rows(y, add, i + 2, rows, (b0 + b1) + (b2 + b3));
    }
    for (; i < rows; i += 2) { /* a last pair */
        ds_v2 a0 = zero, a1 = zero, a2 = zero, a3 = zero;
        const double *r = Rt + i;
        int j = 0;
        for (; j + 4 <= len; j += 4, r += 4 * (long)ld) {
            a0 += LD2(r) * (ds_v2){z[j], z[j]};
            a1 += LD2(r + ld) * (ds_v2){z[j + 1], z[j + 1]};
            a2 += LD2(r + 2 * (long)ld) * (ds_v2){z[j + 2], z[j + 2]};
            a3 += LD2(r + 3 * (long)ld) * (ds_v2){z[j + 3], z[j + 3]};
        }
        for (; j < len; j++, r += ld) a0 += LD2(r) * (ds_v2){z[j], z[j]};
        put_rows(y, add, i, rows, (a0 + a1) + (a2 + a3));
    }
}

/* sum_q (sum_i Lq[i] v[i])^2 + d, each inner sum from 0.0 in the order of i (one accumulator, as
 * the damping loop's u), the squares added to d in the order of q; from LtT (n x ld: LtT[i ld + q]).
 * (lanes_sum1's loop with the squares fused in: lanes_sum1 into an array, then the squares, is the
 * same sum in 1.5 % more instructions of an engagement, at every internal step) */
static double lanes_squares(const double *LtT, int ld, int rows, const double *v, int n, double d)
{
    const ds_v2 zero = {0.0, 0.0};
    for (int q = 0; q < rows; q += 4) {
        ds_v2 u = zero, w = zero;
        const double *r = LtT + q;
        const int two = q + 2 < rows;
        for (int i = 0; i < n; i++, r += ld) {
            ds_v2 vi = {v[i], v[i]};
            u += LD2(r) * vi;
            if (two) w += LD2(r + 2) * vi;
        }
        d += u[0] * u[0];
        if (q + 1 < rows) d += u[1] * u[1];
        if (two) {
            d += w[0] * w[0];
            if (q + 3 < rows) d += w[1] * w[1];
        }
    }
    return d;
}

/* y[i] = sum_j Rt[j ld + i] z[j] for i < rows, each from 0.0 in the order of j (one accumulator) */
static void lanes_sum1(const double *Rt, int ld, int rows, const double *z, int len, double *y)
{
    const ds_v2 zero = {0.0, 0.0};
    for (int i = 0; i < rows; i += 4) {
        ds_v2 u = zero, w = zero;
        const double *r = Rt + i;
        const int two = i + 2 < rows;
        for (int j = 0; j < len; j++, r += ld) {
            ds_v2 zj = {z[j], z[j]};
            u += LD2(r) * zj;
            if (two) w += LD2(r + 2) * zj;
        }
        put_rows(y, NULL, i, rows, u);
        if (two) put_rows(y, NULL, i + 2, rows, w);
    }
}
#else
static void lanes_dot4(const double *Rt, int ld, int rows, const double *z, int len, const double *add, double *y)
{
    for (int i = 0; i < rows; i++) {
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        int j = 0;
        for (; j + 4 <= len; j += 4) {
            s0 += Rt[(long)j * ld + i] * z[j];
            s1 += Rt[(long)(j + 1) * ld + i] * z[j + 1];
            s2 += Rt[(long)(j + 2) * ld + i] * z[j + 2];
            s3 += Rt[(long)(j + 3) * ld + i] * z[j + 3];
        }
        for (; j < len; j++) s0 += Rt[(long)j * ld + i] * z[j];
        y[i] = add ? ((s0 + s1) + (s2 + s3)) + add[i] : (s0 + s1) + (s2 + s3);
    }
}

static void lanes_sum1(const double *Rt, int ld, int rows, const double *z, int len, double *y)
{
    for (int i = 0; i < rows; i++) {
        double u = 0.0;
        for (int j = 0; j < len; j++) u += Rt[(long)j * ld + i] * z[j];
        y[i] = u;
    }
}

static double lanes_squares(const double *LtT, int ld, int rows, const double *v, int n, double d)
{
    for (int q = 0; q < rows; q++) {
        double u = 0.0;
        for (int i = 0; i < n; i++) u += LtT[(long)i * ld + q] * v[i];
        d += u * u;
    }
    return d;
}
#endif

/* libm's pow itself, which Python's ** (and numpy's scalar **) call: through a volatile pointer,
 * since the compiler makes pow(x, 2) into x * x, and libm's pow differs from that product in the
 * last bit for some x (measured: ds_switch's stop energy, one state in 3200) */
static double (*volatile libm_pow)(double, double) = pow;

/* droopstop.events.hermite_dip: the parameter s in (0, 1) of the interpolant's extremum towards
 * the event side, or -1 when there is none */
static double hermite_dip_at(double g0, double g1, double d0, double d1, int falling)
{
    double a = 6 * g0 + 3 * d0 - 6 * g1 + 3 * d1;
    double b = -6 * g0 - 4 * d0 + 6 * g1 - 2 * d1;
    double c = d0;
    double roots[2];
    int nr = 0;
    if (fabs(a) > 1e-300) {
        double disc = b * b - 4 * a * c;
        if (disc >= 0) {
            double sq = sqrt(disc);
            roots[0] = (-b - sq) / (2 * a);
            roots[1] = (-b + sq) / (2 * a);
            if (roots[0] > roots[1]) { double t = roots[0]; roots[0] = roots[1]; roots[1] = t; }
            nr = 2;
        }
    } else if (fabs(b) > 1e-300) {
        roots[0] = -c / b;
        nr = 1;
    }
    for (int k = 0; k < nr; k++) {
        double s = roots[k];
        if (0.0 < s && s < 1.0) {
            double curv = 2 * a * s + b;
            if ((falling && curv > 0) || (!falling && curv < 0)) {
                double s2 = libm_pow(s, 2), s3 = libm_pow(s, 3);
                double p = (2 * s3 - 3 * s2 + 1) * g0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * g1 + (s3 - s2) * d1;
                if ((falling && p <= 0) || (!falling && p > 0)) return s;
            }
        }
    }
    return -1.0;
}

static int hermite_dip(double g0, double g1, double d0, double d1, int falling)
{
    return hermite_dip_at(g0, g1, d0, d1, falling) >= 0.0;
}

/* droopstop.events.first_hit for one step, gap and rate gp, dp before and g, d after it:
 * 1 when the step may hold the event */
static int may_hit(double gp, double dp, double g, double d, double h, int falling, int inside)
{
    int ht, dip;
    if (falling) {
        ht = (gp > 0 && 0 >= g) || (inside && gp <= 0 && ((g <= 0 && d <= 0) || dp <= 0));
        dip = !ht && gp > 0 && g > 0 && dp < 0 && 0 < d;
    } else {
        ht = gp <= 0 && 0 < g;
        dip = !ht && gp <= 0 && g <= 0 && dp > 0 && 0 > d;
    }
    if (dip) ht = hermite_dip(gp, g, dp * h, d * h, falling);
    return ht;
}

/* the generalised load g = T^T f (n) of a physical load f (N) */
static void generalised(const ds_plan *p, const double *f, double *g)
{
    lanes_sum1(p->T, p->na, p->n, f, p->N, g); /* g[j] = sum_k T[k][j] f[k], from 0.0 in k's order */
}

/* the held load f (N) and its generalised g (n) at the state x, v (droopstop.rotor.RotorRun.configure) */
static void held_load(const ds_plan *p, const double *x, const double *v, const double *in, const double *vz,
                      double *f, double *g, double *work_ns)
{
    const int n = p->n, N = p->N, ns = p->ns;
    const double omega = in[0], rest = in[1], cps = in[2], sps = in[3], vx = in[4], vy = in[5], theta0 = in[6];
    if (rest != 0.0) {
        lanes_dot4(p->KGT, p->ld_N, N, x, n, p->KGo, f); /* KGo[k] + (K_G T)_k . x */
        for (int k = 0; k < N; k++) f[k] = -rest * f[k];
    } else
        for (int k = 0; k < N; k++) f[k] = 0.0;
    if (p->has_aero) {
        const double ur = vx * cps + vy * sps, uc = vx * sps - vy * cps;
        double st = sin(theta0), ct = cos(theta0);
        double *Fz = work_ns;
        double *sa = work_ns + ns, *ca = work_ns + 2 * ns, *cphi = work_ns + 3 * ns, *sphi = work_ns + 4 * ns;
        double *u2s = work_ns + 5 * ns;
        double smax = 0.0;
        double sv[ns + 1], s1x[ns + 1]; /* (S T)_i . v, S1o_i + (S1 T)_i . x */
        lanes_dot4(p->ST, p->ld_ns, ns, v, n, NULL, sv);
        if (ur != 0.0) lanes_dot4(p->S1T, p->ld_ns, ns, x, n, p->S1o, s1x);
        for (int i = 0; i < ns; i++) {
            double ut = omega * p->radii[i] + uc;
            double up = vz[i] - sv[i];
            if (ur != 0.0) up -= ur * s1x[i];
            double u2 = ut * ut + up * up, u = sqrt(u2);
            double inv = 1.0 / (u > 0.0 ? u : 1.0);
            cphi[i] = ut * inv;
            sphi[i] = up * inv;
            if (p->twist != 0.0) {
                st = sin(theta0 + p->twist_shape[i]);
                ct = cos(theta0 + p->twist_shape[i]);
            }
            sa[i] = st * cphi[i] + ct * sphi[i];
            ca[i] = ct * cphi[i] - st * sphi[i];
            u2s[i] = u2;
            if (fabs(sa[i]) > smax) smax = fabs(sa[i]);
        }
        const int attached = smax <= p->sin_stall;
        for (int i = 0; i < ns; i++) {
            double sc = sa[i] * ca[i], ss = sa[i] * sa[i], cl, cd;
            if (attached) {
                cl = p->lift_slope * sc;
                cd = p->cd0 + p->drag_rise * ss;
            } else {
                double uu = (fabs(sa[i]) - p->sin_stall) / (p->sin_hi - p->sin_stall);
                uu = uu < 0.0 ? 0.0 : (uu > 1.0 ? 1.0 : uu);
                double sep = uu * uu * (3.0 - 2.0 * uu);
                cl = ((1.0 - sep) * p->lift_slope + sep * p->plate_normal) * sc;
                cd = p->cd0 + ((1.0 - sep) * p->drag_rise + sep * p->plate_normal) * ss;
            }
            Fz[i] = p->q_factor * u2s[i] * (cl * cphi[i] + cd * sphi[i]);
        }
        lanes_dot4(p->STdr, p->ld_N, N, Fz, ns, f, f); /* f[k] + (S_dr^T)_k . F_z */
    }
    generalised(p, f, g);
}

/* Up to m internal steps of a communication step (see the file's comment).
 *   z0 (3n) the state, in (8): Omega, Omega^2 - Omega_q^2, cos psi, sin psi, V_x, V_y, theta_0 at psi,
 *   and whether the held load is given (1: f holds it and z0's acceleration is already the one for
 *   it: the rest of an interval after an event; 0: computed from z0, the acceleration recomputed);
 *   vz (ns) the airwake; work: at least 11 n + N + 6 ns + 3 n_ev (+ r with a stacked operator) doubles.
 * Returns k, the steps taken before the first that may hold an event (k = m: all of them, and
 * then out (7 + ng) holds the outputs of the last state: hinge angle, tip deflection, tip velocity,
 * hinge rate, stop moment, mechanical energy, root moment, strains), having written z1 (3n, the
 * state after k steps), f (N, the held load when has_load) and books (2: the dissipation and the
 * external work of the k steps).  A stacked operator has no states between: there k is m or 0.
 * Returns -1 (nothing to keep) when a load or a state is not finite. */
int ds_step(const ds_plan *p, const double *z0, const double *in, const double *vz, double *z1, double *f,
            double *out, double *books, double *work, int m)
{
    const int n = p->n, N = p->N, s = 3 * n, n_ev = p->n_ev;
    double *za = work, *zb = za + s, *g = zb + s, *rhs = g + n, *bg = rhs + n, *fl = bg + s, *wns = fl + N;
    double *gp = wns + 6 * p->ns, *dp = gp + n_ev, *lo = dp + n_ev, *y = lo + n_ev;
    const int given = in[7] != 0.0;
    if (m < 1) return -1;
    memcpy(za, z0, sizeof(double) * s);
    const double *x0 = z0, *v0 = z0 + n;
    for (int i = 0; i < n; i++) g[i] = 0.0;
    if (p->has_load) {
        if (given) {
            memcpy(fl, f, sizeof(double) * N);
            generalised(p, fl, g);
        } else
            held_load(p, x0, v0, in, vz, fl, g, wns);
        for (int k = 0; k < N; k++)
            if (!isfinite(fl[k])) return -1;
        /* the acceleration of the new load: M^-1 (f_c - C v - K x + g) */
        if (!given) {
            for (int i = 0; i < n; i++)
                rhs[i] = p->fc[i] - dot(p->C + (long)i * n, v0, n) - dot(p->K + (long)i * n, x0, n) + g[i];
            for (int i = 0; i < n; i++) za[2 * n + i] = p->has_minv ? dot(p->Minv + (long)i * n, rhs, n) : rhs[i];
        }
    }
    for (int e = 0; e < n_ev; e++) lo[e] = (p->loaded[e] && p->has_load) ? dot(p->lrow + (long)e * N, fl, N) : 0.0;
    double diss = 0.0;
    double *zn;
    int done = m;
    if (p->W) {
        if (m != p->m) return -1;
        const int re = 2 * (m + 1) * n_ev;
        for (int i = 0; i < p->r; i++) {
            double t = dot(p->W + (long)i * s, za, s) + p->w[i];
            if (p->has_load) t += dot(p->H + (long)i * n, g, n);
            y[i] = t;
        }
        for (int i = 0; i < re; i++)
            if (!isfinite(y[i])) return -1;
        for (int e = 0; e < n_ev && done; e++) {
            const double *G = y + 2 * (m + 1) * e, *D = G + (m + 1);
            double ga = G[0] + lo[e], da = D[0];
            for (int k = 1; k <= m; k++) {
                double ge = G[k] + lo[e], de = D[k];
                if (may_hit(ga, da, ge, de, p->h, p->falling[e], p->inside[e])) {
                    done = 0; /* no states between: the rest from the start */
                    break;
                }
                ga = ge;
                da = de;
            }
        }
        if (done) {
            for (int i = 0; i < p->n_u; i++) diss += y[re + i] * y[re + i];
            zn = y + re + p->n_u;
            for (int i = 0; i < s; i++)
                if (!isfinite(zn[i])) return -1;
        } else
            zn = za;
    } else {
        double *zc = za;
        const double h = p->h, h2 = 0.5 * h, h4 = 0.25 * h * h;
        zn = zb;
        /* the constant part of every step's acceleration rows, c_a + B_a g, and the gaps before */
        for (int i = 2 * n; i < s; i++) bg[i] = p->has_load ? p->c[i] + dot(p->B + (long)i * n, g, n) : p->c[i];
        for (int e = 0; e < n_ev; e++) {
            gp[e] = dot(p->E + (long)e * n, za, n) + p->eoff[e] + lo[e];
            dp[e] = dot(p->E + (long)e * n, za + n, n);
        }
        for (int k = 1; k <= m; k++) {
            /* the acceleration rows of A (the Newmark solve), then the two Newmark updates:
             * a third of the products of z1 = A z0 + c + B g */
            lanes_dot4(p->At, p->na, n, zc, s, bg + 2 * n, zn + 2 * n);
            for (int i = 0; i < n; i++) {
                double as = zc[2 * n + i] + zn[2 * n + i];
                zn[n + i] = zc[n + i] + h2 * as;
                zn[i] = zc[i] + h * zc[n + i] + h4 * as;
            }
            /* (no finiteness check per step: a state that is not finite makes every entry of the
             * next one NaN, through the acceleration rows, which read all of it, so the checks of
             * the step that may hold an event and of the last state below see it, and return -1 as
             * a check here would have) */
            int hit = 0;
            for (int e = 0; e < n_ev; e++) {
                double ge = dot(p->E + (long)e * n, zn, n) + p->eoff[e] + lo[e];
                double de = dot(p->E + (long)e * n, zn + n, n);
                if (may_hit(gp[e], dp[e], ge, de, p->h, p->falling[e], p->inside[e])) hit = 1;
                gp[e] = ge;
                dp[e] = de;
            }
            if (hit) {
                for (int i = 0; i < s; i++)
                    if (!isfinite(zn[i])) return -1;
                done = k - 1; /* step k may hold an event: the state before it */
                break;
            }
            /* the step's mean velocity once, then its damping roots (the same products) */
            double *vb = bg; /* (bg's first 2n entries are free: only its acceleration rows are used) */
            for (int i = 0; i < n; i++) vb[i] = 0.5 * (zc[n + i] + zn[n + i]);
            diss = lanes_squares(p->LtT, p->nq, p->n_lt, vb, n, diss);
            double *t = zc;
            zc = zn;
            zn = t;
        }
        zn = zc; /* the last state taken */
        for (int i = 0; i < s; i++)
            if (!isfinite(zn[i])) return -1;
    }
    if (!isfinite(diss)) return -1;
    double work_ext = 0.0;
    if (p->has_load)
        for (int i = 0; i < n; i++) work_ext += g[i] * (zn[i] - x0[i]);
    memcpy(z1, zn, sizeof(double) * s);
    if (p->has_load) memcpy(f, fl, sizeof(double) * N);
    books[0] = diss;
    books[1] = work_ext;
    if (done < m) return done;
    /* outputs of z1 = [x1, v1, a1] */
    const int nl = p->nl, ng = p->ng;
    double cols[64], q[2] = {0.0, 0.0};
    if (nl > 64) return -1;
    double yl[nl + 2 * n + 1]; /* the rows of L applied to [x1, v1] */
    lanes_dot4(p->L, p->ld_L, nl + 2 * n, zn, 2 * n, NULL, yl);
    for (int i = 0; i < nl; i++) cols[i] = yl[i] + p->off[i];
    for (int c = 0; c < 2; c++)
        for (int i = 0; i < n; i++) q[c] += zn[c * n + i] * yl[nl + c * n + i];
    double oKo = p->oKo;
    if (p->G) {
        double qg = 0.0, yg[n + 1];
        lanes_dot4(p->G, p->na, n, zn, n, NULL, yg);
        for (int i = 0; i < n; i++) qg += zn[i] * yg[i];
        q[0] += p->w2 * qg;
        cols[3 + ng] += p->w2 * dot(p->g, zn, n);
        oKo += p->w2 * p->oGo;
    }
    if (p->rrow) cols[7 + ng] = dot(p->rrow, zn, n) + p->roff;
    double beta = cols[0], moment = 0.0, st = 0.0;
    if (p->stop_kind == 2) {
        moment = cols[7 + ng] + (p->has_load && p->reaction_load ? dot(p->reaction_load, fl, N) : 0.0);
        double rel = beta - p->stop_angle;
        st = 0.5 * p->K_beta * rel * rel;
    } else if (p->stop_kind == 1) {
        double rel = beta - p->stop_angle;
        moment = -p->K_beta * rel;
        st = 0.5 * p->K_beta * rel * rel;
    }
    double kinetic = 0.5 * q[1], elastic = 0.5 * q[0] + cols[3 + ng] + 0.5 * oKo, gravity = -cols[4 + ng];
    out[0] = beta;
    out[1] = cols[1];
    out[2] = cols[6 + ng];
    out[3] = cols[5 + ng];
    out[4] = moment;
    out[5] = kinetic + elastic + st + gravity;
    out[6] = cols[2 + ng];
    for (int k = 0; k < ng; k++) out[7 + k] = cols[2 + k];
    return m;
}

/* ds_step with the inputs as the caller holds them and its fixed buffers in one context, so that
 * a communication step passes five arguments, not ten (each costs the caller ~0.1 us in ctypes):
 *   u (9): Omega, Omega^2 - Omega_q^2, psi, theta_0, theta_1c, theta_1s, V_x, V_y, held load given;
 * cos psi, sin psi and theta_0 at psi are computed here as droopstop.kernel.KernelStep computed
 * them in Python (libm's cos and sin, the same sums), and the held load f follows z1 (3n). */
typedef struct {
    double u[9];
    const double *vz;
    double *out, *books, *work;
    double bounds[4]; /* the inputs' bounds (droopstop.rotor): Omega_max, |theta|, |V|, |V_z| */
} ds_ctx;

int ds_step_ctx(const ds_plan *p, const double *z0, double *z1, const ds_ctx *c, int m)
{
    const double *u = c->u, *b = c->bounds;
    double in[8];
    /* inputs outside their bounds (or NaN) are declined: the reference refuses the interval, naming
     * the value (RotorRun.configure) */
    if (!(u[0] >= 0.0 && u[0] <= b[0])) return -1;
    if (!(fabs(u[3]) <= b[1] && fabs(u[4]) <= b[1] && fabs(u[5]) <= b[1])) return -1;
    if (!(fabs(u[6]) <= b[2] && fabs(u[7]) <= b[2])) return -1;
    if (p->has_aero)
        for (int i = 0; i < p->ns; i++)
            if (!(fabs(c->vz[i]) <= b[3])) return -1;
    const double cps = cos(u[2]), sps = sin(u[2]);
    in[0] = u[0];
    in[1] = u[1];
    in[2] = cps;
    in[3] = sps;
    in[4] = u[6];
    in[5] = u[7];
    in[6] = u[3] + u[4] * cps + u[5] * sps;
    in[7] = u[8];
    return ds_step(p, z0, in, c->vz, z1, z1 + 3 * p->n, c->out, c->books, c->work, m);
}

/* ---------------------------------------------------------------------------------------------
 * Many communication steps in one call: droopstop.rotor.RotorRun.history's loop over the
 * intervals [t0 + k dt, min(t0 + (k + 1) dt, t_end)] with the inputs evaluated ahead (a table), for
 * as long as each interval is the one KernelStep.step would take with the plan of the last step:
 * the stops kept (the ratio Omega / Omega_N strictly inside the band where the schedule keeps
 * them), the same rotor-speed level (Omega_q), the same held-load kind, n0 = ceil((t1 - t) / dt_s
 * (1 - 1e-12)) > 1 internal steps (within the work limit) of the plan's size h, and all n0 of them
 * event-free (ds_step_ctx returned n0).  The first interval that is not stops the loop before it
 * changes anything, and Python takes it (KernelStep.step, else the reference).  The arithmetic of
 * every check, of the state's time, the azimuth psi += Omega (t1 - t) and the books is the
 * Python's, in its order, so a row is the one RotorRun._row records after KernelStep.step.
 *
 * The input table: per interval Omega, theta_0, theta_1c, theta_1s, V_x, V_y, then ns airwake
 * velocities.  Rows (12 per interval): RotorHistory.COLUMNS (t, hinge angle, tip deflection, tip
 * velocity, hinge rate, status, psi, Omega_q, mechanical energy, dissipated, impact loss, external
 * work).  The states go alternately to the two halves of zbuf (2 (3n + N) doubles: the state and
 * the held load after it), r->last says which half holds the last.
 * --------------------------------------------------------------------------------------------- */
typedef struct {
    int n_in, width, has_aero, work_limit; /* work_limit < 0: none */
    long long k0;                           /* the first row's interval index in the run */
    double t0, dt, t_end;                   /* the run's start, interval and end [s] */
    double lo, hi, nominal, q, omega_level, status; /* stop band (of Omega / Omega_N), Omega_N, quantum */
    double dt_solver, h;                    /* the solver's dt, the plan's (= the last step's) step */
    double t, psi, diss, loss, work;        /* in and out: the run's state */
    long long n_steps;                      /* in and out: the solver's internal steps */
    int taken, last;                        /* out: intervals taken, the half holding the last state */
} ds_run_t;

int ds_run(const ds_plan *p, const double *z0, double *zbuf, ds_ctx *c, double *vz, const double *in,
           double *rows, ds_run_t *r)
{
    const int stride = 3 * p->n + p->N, ns = r->width - 6;
    const double *zc = z0;
    int half = 0;
    r->taken = 0;
    for (int j = 0; j < r->n_in; j++) {
        const double *u = in + (long)j * r->width;
        const double omega = u[0], ratio = omega / r->nominal;
        if (!(r->lo < ratio && ratio < r->hi)) break; /* the schedule may change the stops */
        const double omega_q = r->q == 0 ? omega : nearbyint(omega / r->q) * r->q; /* round(): half to even */
        if (!(omega_q == r->omega_level)) break;                                    /* a new level */
        const double rest = omega * omega - omega_q * omega_q;
        if ((r->has_aero || rest != 0) != p->has_load) break;
        double t1 = r->t0 + (double)(r->k0 + j + 1) * r->dt;
        if (t1 > r->t_end) t1 = r->t_end;
        const double ts = r->t;
        if (!(t1 > ts)) break;
        const double n0d = ceil((t1 - ts) / r->dt_solver * (1.0 - 1e-12));
        if (!(n0d > 1) || n0d > 1e9 || (r->work_limit >= 0 && n0d > r->work_limit)) break;
        const int n0 = (int)n0d;
        double h = (t1 - ts) / n0;
        const double prev = r->h;
        if (fabs(h - prev) <= 1e-9 * h) h = prev;
        if (h != prev) break; /* another plan */
        c->u[0] = omega;
        c->u[1] = rest;
        c->u[2] = r->psi;
        for (int i = 1; i < 6; i++) c->u[2 + i] = u[i];
        c->u[8] = 0.0;
        for (int i = 0; i < ns; i++) vz[i] = u[6 + i];
        double *zn = zbuf + (long)half * stride;
        if (ds_step_ctx(p, zc, zn, c, n0) != n0) break; /* a possible event (or a failure): Python's */
        r->diss += c->books[0];
        r->n_steps += n0;
        if (p->has_load) r->work += c->books[1];
        r->t = t1;
        r->psi += omega * (t1 - ts);
        double *row = rows + 12L * j;
        const double *o = c->out;
        row[0] = t1;
        row[1] = o[0];
        row[2] = o[1];
        row[3] = o[2];
        row[4] = o[3];
        row[5] = r->status;
        row[6] = r->psi;
        row[7] = r->omega_level;
        row[8] = o[5];
        row[9] = r->diss;
        row[10] = r->loss;
        row[11] = r->work;
        zc = zn;
        r->last = half;
        half ^= 1;
        r->taken = j + 1;
    }
    return r->taken;
}

/* cos and sin of each of n angles (a test that they are Python's math.cos and math.sin) */
void ds_cos_sin(const double *x, int n, double *out)
{
    for (int i = 0; i < n; i++) {
        out[2 * i] = cos(x[i]);
        out[2 * i + 1] = sin(x[i]);
    }
}

/* ---------------------------------------------------------------------------------------------
 * Event location inside one Newmark step: droopstop.solvers.newmark.NewmarkSolver._first_event
 * and _locate, for a phase without external loads (a held load is constant over the step).
 *
 * The sub-step map from z0 is the direct Newmark step of size s (NewmarkSolver._direct):
 *
 *   (M + s/2 C + s^2/4 K) a1 = f + g - C (v0 + s/2 a0) - K (x0 + s v0 + s^2/4 a0)
 *   v1 = v0 + s/2 (a0 + a1),   x1 = x0 + s v0 + s^2/4 (a0 + a1)
 *
 * (elementwise for a diagonal phase, M = I; otherwise factorised by LAPACK's getrf/getrs, the
 * routines scipy.linalg.lu_factor/lu_solve call), except at s = h, the full step, whose state z1
 * the caller computed as the reference does.  An event's root is found by scipy's own brentq (the C
 * routine scipy.optimize.brentq wraps, through scipy.optimize.cython_optimize), with the
 * reference's tolerances, bracket shrink and nudges (droopstop.events.locate).  Python passes the
 * addresses of brentq, getrf and getrs: this file still needs no headers and no link to anything.
 * --------------------------------------------------------------------------------------------- */
typedef double (*ds_fun)(double, void *);
typedef struct { int funcalls, iterations, error_num; double root; } ds_zeros_out;
typedef double (*ds_brentq)(ds_fun, double, double, void *, double, double, int, ds_zeros_out *);
typedef void (*ds_getrf)(int *, int *, double *, int *, int *, int *);
typedef void (*ds_getrs)(char *, int *, int *, double *, int *, int *, double *, int *, int *);
typedef double (*ds_ddot)(int *, double *, int *, double *, int *);
typedef void (*ds_dgemv)(char *, int *, int *, double *, double *, int *, double *, int *, double *, double *, int *);

typedef struct {
    int n, n_ev, diagonal;
    double omega_max;                 /* diagonal: the largest natural frequency [rad/s]; < 0 none */
    const double *M, *C, *K;          /* n x n (not diagonal) */
    const double *c_diag, *k_diag;    /* n (diagonal): 2 zeta omega, omega^2 */
    const double *f;                  /* n: constant generalised load */
    const double *const *E;           /* n_ev rows (n each): the events' own arrays (see dot1) */
    const double *eoff;               /* n_ev: gap offsets */
    const int *falling, *inside, *loaded;
    int einsum_order;                 /* quad_form sums as numpy's einsum does here (see there) */
    int M_f, C_f, K_f;                /* 1: that matrix is stored column by column (Fortran order) */
    ds_brentq brentq;
    ds_getrf getrf;
    ds_getrs getrs;
    ds_ddot ddot;
    ds_dgemv dgemv;
} ds_phase;

/* the products of the location through the BLAS numpy's "@" calls (ddot; dgemv, as a row-major
 * cblas_dgemv becomes): scipy's copy of OpenBLAS, whose kernels reproduce numpy's bit for bit
 * (checked when the Locator is made), so a step's event is located with the reference's numbers.
 * Some kernels (SSE2's) sum in an order that depends on the address's 16-byte alignment: the
 * operands are the reference's own arrays (event rows, M, C, K, the states) or temporaries at
 * 16-byte boundaries, as numpy allocates its own. */
static double dot1(const ds_phase *ph, const double *a, const double *b, int n)
{
    int nn = n, one = 1;
    return ph->ddot(&nn, (double *)a, &one, (double *)b, &one);
}

/* y = A x for a rows x cols A stored by rows with row stride lda (numpy's A @ x, A a view), or
 * (fortran) by columns with column stride lda */
static void matvec_rows(const ds_phase *ph, const double *A, int fortran, int rows, int cols, int lda,
                        const double *x, double *y)
{
    int r = rows, c = cols, ld = lda, one = 1;
    double alpha = 1.0, beta = 0.0;
    char trans = fortran ? 'N' : 'T';
    if (rows == 1) { /* numpy's matmul takes one row times a vector as a dot product */
        y[0] = dot1(ph, A, x, cols);
        return;
    }
    if (fortran)
        ph->dgemv(&trans, &r, &c, &alpha, (double *)A, &ld, (double *)x, &one, &beta, y, &one);
    else
        ph->dgemv(&trans, &c, &r, &alpha, (double *)A, &ld, (double *)x, &one, &beta, y, &one);
}

/* the first 16-byte boundary at or after p (numpy's own arrays start at one, see dot1) */
static double *aligned(double *p) { return (double *)(((unsigned long)p + 15) & ~15UL); }

/* element (i, j) of an n x n matrix stored by rows or by columns */
#define AT(A, f, i, j, n) ((f) ? (A)[(long)(j) * (n) + (i)] : (A)[(long)(i) * (n) + (j)])

double ds_dot(const ds_phase *ph, const double *a, const double *b, int n) { return dot1(ph, a, b, n); }

/* NewmarkSolver._build_operator of a coupled phase (not diagonal), the same arithmetic in the
 * same order, with the same LAPACK calls (getrf once, getrs for each right-hand side block, as
 * scipy's dgetrf/dgetrs wrappers make them on column-major copies) and numpy's B @ f (gemv):
 *   Keff = (M + (h/2) C) + (h^2/4) K,  G_x = -Keff^-1 K,  G_v = -Keff^-1 (C + h K),
 *   G_a = -Keff^-1 ((h/2) C + (h^2/4) K),  Kinv = Keff^-1;
 *   A = [[I + (h^2/4) G_x, h I + (h^2/4) G_v, (h^2/4) (I + G_a)],
 *        [(h/2) G_x, I + (h/2) G_v, (h/2) (I + G_a)],
 *        [G_x, G_v, G_a]]    (3n x 3n, by rows)
 *   B = [(h^2/4) Kinv; (h/2) Kinv; Kinv] (3n x n, by columns, as numpy's vstack of them),  c = B f.
 * M, C, K (n x n) by rows, or by columns where M_f, C_f, K_f; ph: only its BLAS and LAPACK functions.
 * work: 5 n^2 + 8 doubles, ipiv: n ints.  Returns 0, or the LAPACK info (A, B, c then unusable). */
int ds_operator(const ds_phase *ph, int n, const double *M, int M_f, const double *C, int C_f, const double *K,
                int K_f, double h, const double *f, double *A, double *B, double *c, double *work, int *ipiv)
{
    const int s = 3 * n;
    const long nn2 = (long)n * n;
    const double hh = 0.5 * h, qq = 0.25 * h * h;
    double *keff = aligned(work), *gx = aligned(keff + nn2), *gv = aligned(gx + nn2), *ga = aligned(gv + nn2);
    double *ki = aligned(ga + nn2);
    for (int j = 0; j < n; j++) /* column-major, as the wrappers' copies */
        for (int i = 0; i < n; i++) {
            const long at = (long)j * n + i;
            const double m = AT(M, M_f, i, j, n), cc = AT(C, C_f, i, j, n), k = AT(K, K_f, i, j, n);
            keff[at] = (m + hh * cc) + qq * k;
            gx[at] = k;
            gv[at] = cc + h * k;
            ga[at] = hh * cc + qq * k;
            ki[at] = i == j ? 1.0 : 0.0;
        }
    int nn = n, info = 0;
    char trans = 'N';
    ph->getrf(&nn, &nn, keff, &nn, ipiv, &info);
    if (info != 0) return info;
    double *rhs[4] = {gx, gv, ga, ki};
    for (int r = 0; r < 4; r++) {
        ph->getrs(&trans, &nn, &nn, keff, &nn, ipiv, rhs[r], &nn, &info);
        if (info != 0) return info;
    }
    for (long i = 0; i < 3 * nn2; i++) A[i] = 0.0; /* (the acceleration rows are written below) */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            const long at = (long)j * n + i; /* (i, j) of the column-major solutions */
            const double x = -gx[at], v = -gv[at], a = -ga[at], e = i == j ? 1.0 : 0.0;
            double *r0 = A + (long)i * s, *r1 = A + (long)(n + i) * s, *r2 = A + (long)(2 * n + i) * s;
            r2[j] = x;
            r2[n + j] = v;
            r2[2 * n + j] = a;
            r1[j] = hh * x;
            r1[n + j] = e + hh * v;
            r1[2 * n + j] = hh * (e + a);
            r0[j] = e + qq * x;
            r0[n + j] = h * e + qq * v;
            r0[2 * n + j] = qq * (e + a);
            B[(long)j * s + i] = qq * ki[at]; /* (by columns: numpy's vstack of the solutions keeps */
            B[(long)j * s + n + i] = hh * ki[at]; /* their column-major order, and B @ f is gemv 'N') */
            B[(long)j * s + 2 * n + i] = ki[at];
        }
    matvec_rows(ph, B, 1, s, n, s, f, c);
    return 0;
}

typedef struct {
    const ds_phase *ph;
    const double *z0, *z1, *g, *lo;   /* g: held generalised load (n) or NULL; lo: event loads */
    double h;                         /* the full step [s] */
    double *zt, *keff, *rhs;          /* work: 3n, n x n, 3n (see ds_first_event) */
    int *ipiv;
    int e, rate;                      /* the event, and whether its rate (not its gap) is wanted */
    int n_direct, fail;
} ds_loc;

/* the state after a step of size s from z0 (see above); NULL when the solve fails */
static const double *sub_step(ds_loc *L, double s)
{
    const ds_phase *ph = L->ph;
    const int n = ph->n;
    const double *x0 = L->z0, *v0 = L->z0 + n, *a0 = L->z0 + 2 * n;
    double *zt = L->zt, *a1 = zt + 2 * n;
    if (s == L->h) return L->z1;
    L->n_direct++;
    const double hs = 0.5 * s, qs = 0.25 * s * s;
    if (ph->diagonal) {
        for (int i = 0; i < n; i++) {
            double f1 = L->g ? ph->f[i] + L->g[i] : ph->f[i];
            double c = ph->c_diag[i], k = ph->k_diag[i];
            a1[i] = (f1 - c * (v0[i] + hs * a0[i]) - k * (x0[i] + s * v0[i] + qs * a0[i])) / (1.0 + hs * c + qs * k);
        }
    } else {
        const int sn = (n + 1) / 2 * 2;
        double *vt = L->rhs + 3 * sn, *xt = vt + sn; /* numpy's temporaries v0 + s/2 a0, x0 + ... */
        for (int i = 0; i < n; i++) {
            vt[i] = v0[i] + hs * a0[i];
            xt[i] = x0[i] + s * v0[i] + qs * a0[i];
        }
        double *cv = L->rhs + sn, *kx = cv + sn;
        matvec_rows(ph, ph->C, ph->C_f, n, n, n, vt, cv);
        matvec_rows(ph, ph->K, ph->K_f, n, n, n, xt, kx);
        for (int i = 0; i < n; i++) {
            double f1 = L->g ? ph->f[i] + L->g[i] : ph->f[i];
            L->rhs[i] = f1 - cv[i] - kx[i];
            for (int j = 0; j < n; j++) /* column-major for LAPACK */
                L->keff[(long)j * n + i] =
                    AT(ph->M, ph->M_f, i, j, n) + hs * AT(ph->C, ph->C_f, i, j, n) + qs * AT(ph->K, ph->K_f, i, j, n);
        }
        int nn = n, one = 1, info = 0;
        char trans = 'N';
        ph->getrf(&nn, &nn, L->keff, &nn, L->ipiv, &info);
        if (info != 0) { L->fail = 1; return NULL; }
        ph->getrs(&trans, &nn, &one, L->keff, &nn, L->ipiv, L->rhs, &nn, &info);
        if (info != 0) { L->fail = 1; return NULL; }
        memcpy(a1, L->rhs, sizeof(double) * n);
    }
    for (int i = 0; i < n; i++) {
        double as = a0[i] + a1[i];
        zt[n + i] = v0[i] + hs * as;
        zt[i] = x0[i] + s * v0[i] + qs * as;
    }
    return zt;
}

/* the event's gap (or rate) after a sub-step s: the function brentq finds the root of */
static double loc_fun(double s, void *arg)
{
    ds_loc *L = (ds_loc *)arg;
    const ds_phase *ph = L->ph;
    const int n = ph->n, e = L->e;
    const double *z = s <= 0.0 ? L->z0 : sub_step(L, s);
    if (z == NULL) return NAN;
    const double *row = ph->E[e];
    if (L->rate) return dot1(ph, row, z + n, n);
    double g = dot1(ph, row, z, n) + ph->eoff[e];
    return ph->loaded[e] ? g + L->lo[e] : g;
}

static int fired(int falling, double g0, double g1) { return falling ? (g0 > 0 && g1 <= 0) : (g0 <= 0 && g1 > 0); }

#define DS_EPS 2.220446049250313e-16

/* NewmarkSolver._locate with droopstop.events.locate (60 nudges): the sub-step in (lo, hi] where
 * the event has happened; -1 on a failure (the caller declines: the reference meets it) */
static double locate(ds_loc *L, int e, int rate, double lo, double hi)
{
    const ds_phase *ph = L->ph;
    L->e = e;
    L->rate = rate;
    const int falling = rate ? 1 : ph->falling[e];
    double g0 = loc_fun(0.0, L);
    /* the sub-step map need not be monotone when stiff modes are unresolved: the first of 8
     * sub-intervals where the event happened */
    int resolved = ph->diagonal && ph->omega_max >= 0.0 && hi * ph->omega_max < 1.0;
    if (!resolved)
        for (int k = 1; k < 8; k++) {
            double hk = lo + (hi - lo) * (double)k / 8;
            if (fired(falling, g0, loc_fun(hk, L))) {
                hi = hk;
                break;
            }
        }
    double g_hi = loc_fun(hi, L);
    if (L->fail) return -1.0;
    double big = hi < 1e-300 ? 1e-300 : hi;
    double xtol = 1e-15 * big;
    ds_zeros_out info = {0, 0, 0, 0.0};
    double r = ph->brentq(loc_fun, lo, hi, L, xtol, 4 * DS_EPS, 200, &info);
    if (info.error_num != 0 || L->fail) return -1.0;
    double a = fabs(r) * 4 * DS_EPS;
    double step = xtol > a ? xtol : a;
    for (int k = 0; k < 60; k++) {
        int hap = fired(falling, g0, loc_fun(r, L));
        if (L->fail) return -1.0;
        if (hap) goto found;
        r = r + step < hi ? r + step : hi;
        step *= 2;
    }
    r = hi;
found:
    if (!(r < hi || fired(falling, g0, g_hi))) return -1.0;
    return r;
}

/* NewmarkSolver._first_event: the earliest event in (0, h] of the step z0 -> z1 (3n each), or none.
 *   g (n) the held generalised load or NULL, lo (n_ev) the events' loads load_row . F;
 *   work: at least 8 n + n^2 + 12 doubles, ipiv: n ints.
 * Returns the event's index and writes h_star [s] and z_star (3n), -1 when there is no event, -2
 * on a failure (nothing written: the reference takes the step).  counts[0]: direct sub-steps taken
 * (the reference's n_factorizations). */
int ds_first_event(const ds_phase *ph, const double *z0, const double *z1, double h, const double *g,
                   const double *lo, double *z_star, double *h_star, double *work, int *ipiv, int *counts)
{
    const int n = ph->n;
    /* every vector at a 16-byte boundary, as numpy's own arrays are (see dot1) */
    const long s3 = (3 * n + 1) / 2 * 2, snn = ((long)n * n + 1) / 2 * 2;
    double *base = aligned(work);
    ds_loc L = {ph, z0, z1, g, lo, h, base, base + s3, base + s3 + snn, ipiv, 0, 0, 0, 0};
    int best = -1;
    double best_h = 0.0;
    counts[0] = 0;
    for (int e = 0; e < ph->n_ev; e++) {
        const double *row = ph->E[e];
        const double lo_e = lo[e];
        double g0 = dot1(ph, row, z0, n) + ph->eoff[e] + lo_e, g1 = dot1(ph, row, z1, n) + ph->eoff[e] + lo_e;
        double r0 = dot1(ph, row, z0 + n, n), r1 = dot1(ph, row, z1 + n, n);
        double hs, hi = -1.0;
        if (ph->falling[e] && ph->inside[e] && g0 <= 0) {
            /* inside the stop (droopstop.events.inside_hit) */
            if (r0 <= 0) hs = 0.0;
            else if (g1 <= 0 && r1 <= 0) hs = locate(&L, e, 1, 0.0, h);
            else continue;
            if (hs < 0.0) return -2;
            if (best < 0 || hs < best_h) { best = e; best_h = hs; }
            continue;
        }
        if (fired(ph->falling[e], g0, g1)) hi = h;
        else {
            double s = hermite_dip_at(g0, g1, r0 * h, r1 * h, ph->falling[e]);
            if (s >= 0.0) {
                L.e = e;
                L.rate = 0;
                double gs = loc_fun(s * h, &L);
                if (L.fail) return -2;
                if (fired(ph->falling[e], g0, gs)) hi = s * h;
            }
        }
        if (hi < 0.0) continue;
        hs = locate(&L, e, 0, 0.0, hi);
        if (hs < 0.0) return -2;
        if (best < 0 || hs < best_h) { best = e; best_h = hs; }
    }
    counts[0] = L.n_direct;
    if (best < 0) return -1;
    const double *zs = best_h == 0.0 ? z0 : sub_step(&L, best_h);
    if (zs == NULL) return -2;
    counts[0] = L.n_direct;
    memcpy(z_star, zs, sizeof(double) * 3 * n);
    *h_star = best_h;
    return best;
}

/* v . C v as numpy.einsum("ki,ij,kj->k", ...) sums it for one row k: one accumulator over i, then
 * j, each term (v_i C_ij) v_j (its iterator's order for three or more coordinates; checked when the
 * Locator is made, ph->einsum_order) */
static double quad_form(const double *v, const double *C, int n)
{
    double o = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) o += v[i] * C[(long)i * n + j] * v[j];
    return o;
}

void ds_quad_forms(const double *v, const double *C, int m, int n, double *out)
{
    for (int k = 0; k < m; k++) out[k] = quad_form(v + (long)k * n, C, n);
}



/* NewmarkSolver._block's arithmetic (NewmarkSolver._scan: the reference's operations, in its
 * order, through the same BLAS; see dot1): up to m event-free steps of size h from z0 (3n),
 *   Z = P z0 + S (+ Q B g),   P = [A; A^2; ..; A^m], S the particular parts, Q = [I; I + A; ..]
 * (NewmarkSolver._powers and _sums), then each event's gap X E^T + off + lo and rate V E^T after
 * every step, scanned as droopstop.events.first_hit, and the damping loss of each step up to the
 * first that may hold an event, h (vbar * vbar) c_diag with vbar the step's mean velocity (h vbar . C
 * vbar for a coupled C).
 *   P, S, Q stored by rows, B by rows or (B_f) by columns.  Z (m x 3n) and sd (m) are written; returns j, the steps before the first possible event (0 if Z
 *   is not finite), or -1 (the reference takes the block) for a coupled C that quad_form cannot sum
 *   as numpy does.
 *   work: at least 3 m n + 3 n + 2 m + m n + 8 doubles. */
int ds_block(const ds_phase *ph, double h, int m, const double *P, const double *S, const double *Q,
             const double *B, int B_f, const double *g, const double *z0, const double *lo, double *Z, double *sd,
             double *work)
{
    const int n = ph->n, s = 3 * n;
    if (m < 1 || (!ph->diagonal && (!ph->einsum_order || n < 3 || ph->C_f))) return -1;
    const long ms = (long)m * s;
    double *y = aligned(work), *bg = aligned(y + ms), *G = aligned(bg + s), *D = aligned(G + m);
    double *vv = aligned(D + m);
    matvec_rows(ph, P, 0, m * s, s, s, z0, y);
    for (long i = 0; i < ms; i++) Z[i] = y[i] + S[i];
    if (g) {
        matvec_rows(ph, B, B_f, s, n, B_f ? s : n, g, bg);
        matvec_rows(ph, Q, 0, m * s, s, s, bg, y);
        for (long i = 0; i < ms; i++) Z[i] += y[i];
    }
    for (long i = 0; i < ms; i++)
        if (!isfinite(Z[i])) return 0;
    int j = m;
    for (int e = 0; e < ph->n_ev; e++) {
        const double *row = ph->E[e];
        matvec_rows(ph, Z, 0, m, n, s, row, G);
        matvec_rows(ph, Z + n, 0, m, n, s, row, D);
        for (int k = 0; k < m; k++) G[k] = G[k] + ph->eoff[e] + lo[e];
        double gp = dot1(ph, row, z0, n) + ph->eoff[e] + lo[e], dp = dot1(ph, row, z0 + n, n);
        int k = 0;
        for (; k < j; k++) {
            if (may_hit(gp, dp, G[k], D[k], h, ph->falling[e], ph->inside[e])) break;
            gp = G[k];
            dp = D[k];
        }
        j = k;
    }
    if (j == 0) return 0;
    for (int k = 0; k < j; k++) {
        const double *vp = k == 0 ? z0 + n : Z + (long)(k - 1) * s + n, *vk = Z + (long)k * s + n;
        double *vbk = vv + (long)k * n;
        for (int i = 0; i < n; i++) {
            double b = 0.5 * (vp[i] + vk[i]);
            vbk[i] = ph->diagonal ? b * b : b;
        }
    }
    if (ph->diagonal)
        matvec_rows(ph, vv, 0, j, n, n, ph->c_diag, sd);
    else
        for (int k = 0; k < j; k++) sd[k] = quad_form(vv + (long)k * n, ph->C, n);
    for (int k = 0; k < j; k++) sd[k] = h * sd[k];
    return j;
}

/* numpy's sum of n <= 128 doubles (its pairwise summation's base case: eight accumulators over
 * blocks of eight, then the rest in order, after its identity 0.0, which makes a sum of negative
 * zeros +0; ndarray.sum of a contiguous array) */
static double numpy_sum(const double *a, int n)
{
    if (n < 8) {
        double res = 0.0;
        for (int i = 0; i < n; i++) res += a[i];
        return res;
    }
    double r[8];
    for (int q = 0; q < 8; q++) r[q] = a[q];
    int i = 8;
    for (; i < n - (n % 8); i += 8)
        for (int q = 0; q < 8; q++) r[q] += a[i + q];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) res += a[i];
    return 0.0 + res;
}

double ds_numpy_sum(const double *a, int n) { return n <= 128 ? numpy_sum(a, n) : NAN; }

/* NewmarkSolver.advance_through's run of event-free blocks, each NewmarkSolver._block (ds_block's
 * arithmetic), from step k0 of a run of `total` steps of size h, until a block stops before a step
 * that may hold an event, one step is left (the reference takes it singly) or the run ends.
 *   marks (n_marks): the run's output steps after k0, ascending; at each one inside a block the
 *   state is kept as the reference keeps it: x, v, the dissipation (the books' value before the
 *   block plus numpy's cumsum of its steps' losses) and the external work after the block, 2n + 2
 *   doubles per snapshot in snaps.  books (2): the dissipation and the external work, updated as
 *   the reference does (+ numpy's sum of a block's losses; + g . (x_j - x_0)).  z (3n): the state,
 *   updated.  block: the reference's BLOCK; Z, sd, work as ds_block's for m = block.
 * Returns the steps taken (k - k0; n_snaps written), or -1 when ds_block declines (nothing kept). */
int ds_blocks(const ds_phase *ph, double h, int k0, int total, int block, const double *P, const double *S,
              const double *Q, const double *B, int B_f, const double *g, double *z, const double *lo,
              const int *marks, int n_marks, double *books, double *snaps, int *n_snaps, double *Z, double *sd,
              double *work)
{
    const int n = ph->n, s = 3 * n;
    double diss = books[0], ext = books[1];
    double *dx = aligned(work + 4L * block * n + 3 * n + 2 * block + 16); /* numpy's x_j - x_0 */
    int k = k0, mi = 0, ns = 0;
    while (mi < n_marks && marks[mi] <= k) mi++;
    while (k < total) {
        int m = total - k < block ? total - k : block;
        if (m <= 1) break;
        int j = ds_block(ph, h, m, P, S, Q, B, B_f, g, z, lo, Z, sd, work);
        if (j < 0) {
            if (k == k0) return -1;
            break;
        }
        if (j == 0) break;
        double ext_after = ext;
        if (g) {
            for (int i = 0; i < n; i++) dx[i] = Z[(long)(j - 1) * s + i] - z[i];
            ext_after = ext + dot1(ph, g, dx, n);
        }
        double c = 0.0;
        for (int i = 1; i <= j; i++) {
            c = i == 1 ? sd[0] : c + sd[i - 1]; /* numpy's cumsum */
            if (mi < n_marks && marks[mi] == k + i) {
                double *out = snaps + (long)ns * (2 * n + 2);
                memcpy(out, Z + (long)(i - 1) * s, sizeof(double) * 2 * n);
                out[2 * n] = diss + c;
                out[2 * n + 1] = ext_after;
                ns++;
                mi++;
            }
        }
        diss = diss + numpy_sum(sd, j);
        ext = ext_after;
        memcpy(z, Z + (long)(j - 1) * s, sizeof(double) * s);
        k += j;
        if (j < m) break;
    }
    books[0] = diss;
    books[1] = ext;
    *n_snaps = ns;
    return k - k0;
}

/* y = A x as the location and the blocks compute it (for the check that it is numpy's A @ x) */
void ds_gemv(const ds_phase *ph, const double *A, int fortran, int rows, int cols, int lda, const double *x, double *y)
{
    matvec_rows(ph, A, fortran, rows, cols, lda, x, y);
}

/* -----------------------------------------------------------------------------------------------
 * ImpactSystem.switch, compiled (ds_switch): the state after a change of contact status and the
 * energies either side of it, the same arithmetic in the same order as the reference's, with numpy's
 * BLAS for its "@" (dot1, matvec_rows) and its einsum's order for the quadratic forms (quad_form):
 *   w = o_s + T_s x, w' = T_s v;  (kinetic, elastic, stop, gravity) = (1/2 w'.M w', 1/2 w.K_h w
 *   [+ 1/2 Omega^2 w.K_G w], 1/2 K_beta (e_beta.w - beta_stop)^2, -F_g.w);  E = sum of the four
 *   x2 = P x + p0, v2 = P v (the M-orthogonal projection; or x2 = x, v2 = v), and with the energy
 *   guard, where E after > E before with kinetic energy k2 > 0, v2 *= sqrt(max(0, (k2 - excess) / k2))
 * ----------------------------------------------------------------------------------------------- */
typedef struct {
    int N, ns, nd;          /* physical DOFs; source and destination coordinates */
    int transfer;           /* 0: x, v kept; 1: x2 = P x + p0, v2 = P v */
    int keeps_state, guard; /* Method.keeps_state(src, dst); Method.energy_guard */
    int has_stop_s, has_stop_d;
    int Ts_f, Ts_ld, Td_f, Td_ld, P_f, P_ld; /* layouts (1: by columns) and leading dimensions */
    const double *Ts, *os, *Td, *od, *P, *p0;
    const double *M, *Kh, *KG; /* N x N by rows (einsum's order, quad_form) */
    const double *e_beta, *Fg; /* N */
    double K_beta, stop_s, stop_d;
} ds_sw;

/* (kinetic, elastic, stop, gravity) of w, w' (ImpactSystem.energy_terms) */
static void energy_terms(const ds_phase *fn, const ds_sw *s, const double *w, const double *wd, int has_stop,
                         double stop, double omega, double *t)
{
    const int N = s->N;
    double st = 0.0;
    if (has_stop) {
        double d = dot1(fn, w, s->e_beta, N) - stop;
        st = 0.5 * s->K_beta * libm_pow(d, 2.0); /* (Python's float ** 2) */
    }
    double el = 0.5 * quad_form(w, s->Kh, N);
    if (omega != 0.0) el += 0.5 * omega * omega * quad_form(w, s->KG, N);
    t[0] = 0.5 * quad_form(wd, s->M, N);
    t[1] = el;
    t[2] = st;
    t[3] = -1.0 * dot1(fn, w, s->Fg, N);
}

static double mechanical_sum(const double *t) { return t[0] + t[1] + t[2] + t[3]; }

/* w = o + T x (numpy's o + T @ x), w' = T v */
static void physical(const ds_phase *fn, const double *T, int T_f, int ld, const double *o, int N, int n,
                     const double *x, const double *v, double *w, double *wd)
{
    matvec_rows(fn, T, T_f, N, n, ld, x, w);
    for (int k = 0; k < N; k++) w[k] = o[k] + w[k];
    matvec_rows(fn, T, T_f, N, n, ld, v, wd);
}

/* x, v (ns each) -> x2, v2 (nd each); res: hinge rate, E before, E after, 1 if v2 was scaled.
 * work: 4 N + 2 nd + 8 doubles.  Returns 0 (or -1: a quadratic form not in einsum's order here) */
int ds_switch(const ds_phase *fn, const ds_sw *s, const double *x, const double *v, double omega, double *x2,
              double *v2, double *res, double *work)
{
    const int N = s->N, nd = s->nd;
    if (!fn->einsum_order) return -1;
    double *w = aligned(work), *wd = aligned(w + N), *y = aligned(wd + N);
    double t[4];
    physical(fn, s->Ts, s->Ts_f, s->Ts_ld, s->os, N, s->ns, x, v, w, wd);
    energy_terms(fn, s, w, wd, s->has_stop_s, s->stop_s, omega, t);
    const double e_before = mechanical_sum(t), st_before = t[2];
    const double rate = dot1(fn, wd, s->e_beta, N);
    if (s->transfer) {
        matvec_rows(fn, s->P, s->P_f, nd, s->ns, s->P_ld, x, y);
        for (int i = 0; i < nd; i++) x2[i] = y[i] + s->p0[i];
        matvec_rows(fn, s->P, s->P_f, nd, s->ns, s->P_ld, v, v2);
    } else {
        memcpy(x2, x, sizeof(double) * nd);
        memcpy(v2, v, sizeof(double) * nd);
    }
    res[0] = rate;
    res[1] = e_before;
    res[3] = 0.0;
    if (s->keeps_state) {
        res[2] = e_before - st_before;
        return 0;
    }
    /* (kept coordinates: the very arrays, as the reference's transfer hands them back; a BLAS
     * kernel's order can depend on an operand's alignment) */
    physical(fn, s->Td, s->Td_f, s->Td_ld, s->od, N, nd, s->transfer ? x2 : x, s->transfer ? v2 : v, w, wd);
    energy_terms(fn, s, w, wd, s->has_stop_d, s->stop_d, omega, t);
    double e_after = mechanical_sum(t);
    const double k2 = t[0];
    if (s->guard && e_after > e_before && k2 > 0) {
        double r = (k2 - (e_after - e_before)) / k2;
        double scale = sqrt(r > 0.0 ? r : 0.0); /* (max(0.0, r): 0.0 unless r > 0) */
        for (int i = 0; i < nd; i++) v2[i] = v2[i] * scale;
        matvec_rows(fn, s->Td, s->Td_f, N, nd, s->Td_ld, v2, wd); /* (w: x2's, unchanged) */
        energy_terms(fn, s, w, wd, s->has_stop_d, s->stop_d, omega, t);
        e_after = mechanical_sum(t);
        res[3] = 1.0;
    }
    res[2] = e_after;
    return 0;
}

/* NewmarkSolver._step_impl of a step of size h with its operator (A, B, c), compiled (ds_single): the
 * reference's arithmetic in its order, with numpy's BLAS for its "@":
 *   z1 = (A z0 + c) [+ B g];  every z1 finite, else -3;  the first event in (0, h] (ds_first_event);
 *   the state kept, z1 or z* at h*, and its books (NewmarkSolver._commit): vbar = 0.5 (v0 + v_k),
 *   diss = h_k (vbar . (C vbar)), work = g . (x_k - x0) (with a held load g).
 * A (3n x 3n), B (3n x n), C (n x n) by rows or (A_f, B_f, C_f) by columns; A NULL: a one-off step,
 * z1 by the direct formula (sub_step).  res: h_k, diss, work.
 * work: 21 n + n^2 + 32 doubles, ipiv: n ints.  Returns the event's index, -1 (none), -2 (declined:
 * nothing to keep, the reference takes the step) or -3 (z1 not finite). */
int ds_single(const ds_phase *ph, const double *A, int A_f, const double *B, int B_f, const double *c,
              const double *C, int C_f, const double *g, const double *z0, double h, const double *lo,
              double *z_out, double *res, double *work, int *ipiv, int *counts)
{
    const int n = ph->n, s = 3 * n;
    const long s3 = (s + 1) / 2 * 2, sn = (n + 1) / 2 * 2;
    double *z1 = aligned(work), *y = z1 + s3, *zs = y + s3, *vb = zs + s3, *cv = vb + sn, *dx = cv + sn;
    double *loc_work = dx + sn;
    double h_star = 0.0;
    int direct = 0;
    counts[0] = 0;
    if (A) {
        matvec_rows(ph, A, A_f, s, s, s, z0, y);
        for (int i = 0; i < s; i++) z1[i] = y[i] + c[i];
        if (g) {
            matvec_rows(ph, B, B_f, s, n, B_f ? s : n, g, y);
            for (int i = 0; i < s; i++) z1[i] = z1[i] + y[i];
        }
    } else {
        /* a one-off step (NewmarkSolver._direct): the direct formula, as the location's sub-steps */
        const long snn = ((long)n * n + 1) / 2 * 2;
        ds_loc L0 = {ph, z0, NULL, g, lo, -1.0, zs, loc_work, loc_work + snn, ipiv, 0, 0, 0, 0};
        const double *zd = sub_step(&L0, h);
        if (zd == NULL) return -2;
        memcpy(z1, zd, sizeof(double) * s);
        direct = L0.n_direct;
    }
    for (int i = 0; i < s; i++)
        if (!isfinite(z1[i])) return -3;
    int k = ds_first_event(ph, z0, z1, h, g, lo, zs, &h_star, loc_work, ipiv, counts);
    if (k == -2) return -2;
    counts[0] += direct;
    const double *zk = k < 0 ? z1 : (h_star == 0.0 ? z0 : zs);
    const double hk = k < 0 ? h : h_star;
    for (int i = 0; i < n; i++) vb[i] = 0.5 * (z0[n + i] + zk[n + i]);
    matvec_rows(ph, C, C_f, n, n, n, vb, cv);
    res[0] = hk;
    res[1] = hk * dot1(ph, vb, cv, n);
    res[2] = 0.0;
    if (g) {
        for (int i = 0; i < n; i++) dx[i] = zk[i] - z0[i];
        res[2] = dot1(ph, g, dx, n);
    }
    memcpy(z_out, zk, sizeof(double) * s);
    return k;
}

/* ---------------------------------------------------------------------------------------------
 * The exact method's event-search window: droopstop.solvers.exact.ExactModalSolver._scan at depth 0,
 * with the reference's decisions, certified.
 *
 * Between contacts the gap of one event is a sum of exponentials and a polynomial (the closed form
 * of ModalSolution.terms, each mode's row folded in):
 *
 *   g(s) = P(s) + sum_t Re(a_t e^(lambda_t s)),   g'(s) = P_d(s) + sum_t Re(b_t e^(lambda_t s))
 *
 * Here e^(lambda s) is advanced from sample to sample by one complex product (e^(lambda d) once per
 * window; e^(lambda s) directly at the window's first two samples and its last), where the
 * reference evaluates exp, cos and sin at every sample and mode.  So the values differ from the
 * reference's in their last bits.  Each sample's value therefore carries a bound delta on
 * |this - reference| (both from exact arithmetic, window-wide, generous):
 *
 *   delta = 2 (m + 16) eps [sum_t |a_t| e^(Re lambda_t s) (2 |lambda_t| s_end + 8 J + 32)
 *                           + 16 sum_k |P|_k s_end^k]       (J samples; and likewise for g')
 *
 * and a decision of the reference (crossed, the safe side, suspicious: exact.py's _scan) is taken
 * only where the values decide it whatever the reference's last bits are:
 *  - a sign, where |g| > delta (the phase start's sample is the reference's own g_start, exact);
 *  - 'suspicious' (the cubic Hermite interpolant within err = g4 h^4 / 384 of the event side):
 *    surely so when an end value is, surely not when a lower (upper) bound of the interpolant,
 *    its Bezier control points refined by up to three halvings, minus delta, minus the
 *    reference's own rounding of hermite_extremum (32 eps of its inputs), clears err.
 * Where neither is sure, the window is the reference's (returns -1).
 *
 * s: the window's ns sample times (the reference's array: k d, the first and last clipped); g_start: g(0), exact; g4: the bound of
 * |g''''|.  cand: the reference's candidate intervals in order, 2 i + 1 for a crossing of [s_i,
 * s_(i+1)] (the last; *ga its start value, whose sign the reference's refinement reads) and 2 i
 * for a suspicious one.  Returns their count, or -1 (uncertain: run the reference's window).
 * --------------------------------------------------------------------------------------------- */
typedef struct {
    int nt, m, falling;
    const double *lre, *lim;     /* nt: lambda_t [1/s] */
    const double *are, *aim;     /* nt: the gap's amplitudes a_t */
    const double *bre, *bim;     /* nt: the rate's amplitudes b_t [1/s] */
    const double *amag, *bmag;   /* nt: bounds of |a_t| and |b_t| with their rounding */
    double pg[4], pd[3];         /* P(s) = pg0 + pg1 s + pg2 s^2 + pg3 s^3 (offsets, loads), P_d(s) */
    double ag[4], ad[3];         /* the sums of the absolute values behind each coefficient */
} ds_xscan;

static void x_direct(const ds_xscan *x, double s, double *zr, double *zi)
{
    for (int t = 0; t < x->nt; t++) {
        double e = exp(x->lre[t] * s), a = x->lim[t] * s;
        zr[t] = e * cos(a);
        zi[t] = e * sin(a);
    }
}

static void x_value(const ds_xscan *x, double s, const double *zr, const double *zi, double *g, double *d)
{
    double G = x->pg[0] + s * (x->pg[1] + s * (x->pg[2] + s * x->pg[3]));
    double D = x->pd[0] + s * (x->pd[1] + s * x->pd[2]);
    for (int t = 0; t < x->nt; t++) {
        G += x->are[t] * zr[t] - x->aim[t] * zi[t];
        D += x->bre[t] * zr[t] - x->bim[t] * zi[t];
    }
    *g = G;
    *d = D;
}

#ifdef LD2
/* the samples between the window's first two and its last: e^(lambda s) advanced by e^(lambda d)
 * and the gap's value and rate in one pass over the terms, two per register (the pad term's
 * amplitudes zero).  The sums are in another order than x_value's: both are within the window's
 * bound of the reference's values (ds_exact_scan's delta), which the decisions are taken on. */
static void x_next_value(const ds_xscan *x, int nt2, double s, double *zr, double *zi, const double *wr,
                         const double *wi, const double *ar, const double *ai, const double *br, const double *bi,
                         double *g, double *d)
{
    ds_v2 G = {0.0, 0.0}, D = {0.0, 0.0};
    for (int t = 0; t < nt2; t += 2) {
        const ds_v2 a = LD2(zr + t), b = LD2(zi + t), c = LD2(wr + t), e = LD2(wi + t);
        const ds_v2 r = a * c - b * e, q = a * e + b * c;
        *(ds_v2u *)(zr + t) = r;
        *(ds_v2u *)(zi + t) = q;
        G += LD2(ar + t) * r - LD2(ai + t) * q;
        D += LD2(br + t) * r - LD2(bi + t) * q;
    }
    *g = x->pg[0] + s * (x->pg[1] + s * (x->pg[2] + s * x->pg[3])) + (G[0] + G[1]);
    *d = x->pd[0] + s * (x->pd[1] + s * x->pd[2]) + (D[0] + D[1]);
}
#endif

/* the minimum (lower = 1) or maximum of the Bezier control points of a cubic, refined by halving
 * (de Casteljau) `levels` times: a bound of the cubic on [0, 1] */
static double bezier_bound(double p0, double p1, double p2, double p3, int levels, int lower)
{
    if (levels == 0) {
        double a = lower ? fmin(p0, p1) : fmax(p0, p1), b = lower ? fmin(p2, p3) : fmax(p2, p3);
        return lower ? fmin(a, b) : fmax(a, b);
    }
    double q0 = 0.5 * (p0 + p1), q1 = 0.5 * (p1 + p2), q2 = 0.5 * (p2 + p3);
    double r0 = 0.5 * (q0 + q1), r1 = 0.5 * (q1 + q2), mid = 0.5 * (r0 + r1);
    double a = bezier_bound(p0, q0, r0, mid, levels - 1, lower), b = bezier_bound(mid, r1, q2, p3, levels - 1, lower);
    return lower ? fmin(a, b) : fmax(a, b);
}

/* +1: surely > 0, -1: surely <= 0, 0: not sure, for a value within del of the reference's */
static int x_sign(double g, double del)
{
    if (g > del)
        return 1;
    if (g < -del || (del == 0.0 && g <= 0.0))
        return -1;
    return 0;
}

/* whether the reference finds [a, b] suspicious: 1 yes, 0 no, -1 not sure (module comment) */
static int x_suspicious(int falling, double ga, double gb, double da, double db, double h, double dela,
                        double delb, double dg, double dd, double g4)
{
    double err = g4 * h * h * h * h / 384.0, lo = err * (1.0 - 1e-12), hi = err * (1.0 + 1e-12);
    double m0 = da * h, m1 = db * h;
    double slack = dg + h * dd / 3.0 + 32.0 * DS_EPS * (fabs(ga) + fabs(gb) + fabs(m0) + fabs(m1));
    double p1 = ga + m0 / 3.0, p2 = gb - m1 / 3.0;
    if (falling) {  /* ext = the minimum; suspicious when ext - err <= 0 */
        if (fmin(ga + dela, gb + delb) <= lo)
            return 1;
        for (int levels = 0; levels <= 3; levels++)
            if (bezier_bound(ga, p1, p2, gb, levels, 1) - slack > hi)
                return 0;
    } else {  /* ext = the maximum; suspicious when ext + err > 0 */
        if (fmax(ga - dela, gb - delb) + lo > 0.0)
            return 1;
        for (int levels = 0; levels <= 3; levels++)
            if (bezier_bound(ga, p1, p2, gb, levels, 0) + slack + hi < 0.0)
                return 0;
    }
    return -1;
}

int ds_exact_scan(const ds_xscan *x, const double *s, int ns, double d, double g_start, double g4, int *cand,
                  double *ga_out)
{
    int nt = x->nt, n = 0, nt2 = nt + (nt & 1) + (nt == 0 ? 2 : 0);
    if (ns < 2)
        return 0;
    double zr[nt2], zi[nt2], wr[nt2], wi[nt2];
    for (int t = 0; t < nt2; t++) zr[t] = zi[t] = wr[t] = wi[t] = 0.0;
#ifdef LD2
    double ar[nt2], ai[nt2], br[nt2], bi[nt2]; /* the amplitudes, the pad's zero */
    for (int t = 0; t < nt2; t++) {
        ar[t] = t < nt ? x->are[t] : 0.0;
        ai[t] = t < nt ? x->aim[t] : 0.0;
        br[t] = t < nt ? x->bre[t] : 0.0;
        bi[t] = t < nt ? x->bim[t] : 0.0;
    }
#endif
    double s_a = s[0], s_b = s[ns - 1], J = ns - 1;
    double bg = 0.0, bd = 0.0;
    for (int t = 0; t < nt; t++) {
        double lam = hypot(x->lre[t], x->lim[t]);
        double e = exp(fmax(x->lre[t] * s_a, x->lre[t] * s_b)), f = 2.0 * lam * s_b + 8.0 * J + 32.0;
        bg += x->amag[t] * e * f;
        bd += x->bmag[t] * e * f;
    }
    bg += 16.0 * (x->ag[0] + s_b * (x->ag[1] + s_b * (x->ag[2] + s_b * x->ag[3])));
    bd += 16.0 * (x->ad[0] + s_b * (x->ad[1] + s_b * x->ad[2]));
    double F = 2.0 * (x->m + 16) * DS_EPS, dg = F * bg, dd = F * bd;
    if (!(dg < INFINITY && dd < INFINITY))
        return -1;
    /* e^(lambda d) of the grid's spacing d: the samples between the first and the last are k d */
    if (ns > 2)
        for (int t = 0; t < nt; t++) {
            double e = exp(x->lre[t] * d), a = x->lim[t] * d;
            wr[t] = e * cos(a);
            wi[t] = e * sin(a);
        }
    double ga, da, gb, db;
    x_direct(x, s[0], zr, zi);
    x_value(x, s[0], zr, zi, &ga, &da);
    double dela = dg;
    if (s[0] == 0.0) { /* the reference's own value at the phase start */
        ga = g_start;
        dela = 0.0;
    }
    for (int j = 1; j < ns; j++) {
        if (j == 1 || j == ns - 1) {
            x_direct(x, s[j], zr, zi);
            x_value(x, s[j], zr, zi, &gb, &db);
        } else {
#ifdef LD2
            x_next_value(x, nt2, s[j], zr, zi, wr, wi, ar, ai, br, bi, &gb, &db);
#else
            for (int t = 0; t < nt; t++) {
                double r = zr[t] * wr[t] - zi[t] * wi[t];
                zi[t] = zr[t] * wi[t] + zi[t] * wr[t];
                zr[t] = r;
            }
            x_value(x, s[j], zr, zi, &gb, &db);
#endif
        }
        /* the safe side: ga > 0 (falling) or ga <= 0 (rising); crossed: gb on the other side */
        int i = j - 1, sa = x_sign(ga, dela), safe = x->falling ? 1 : -1;
        if (sa == 0)
            return -1;
        if (sa == safe) {
            int sb = x_sign(gb, dg);
            if (sb == 0)
                return -1;
            if (sb == -safe) {
                cand[n++] = 2 * i + 1;
                *ga_out = ga;
                return n;
            }
            int k = x_suspicious(x->falling, ga, gb, da, db, s[j] - s[i], dela, dg, dg, dd, g4);
            if (k < 0)
                return -1;
            if (k)
                cand[n++] = 2 * i;
        }
        ga = gb;
        da = db;
        dela = dg;
    }
    return n;
}

/* ---------------------------------------------------------------------------------------------
 * The exact method's batched outputs: droopstop.solvers.exact.ExactModalSolver._snapshots' rows,
 * the reference's arithmetic to the bit.  numpy computes the functions whose rounding depends on
 * the platform (exp, cos, sin, power; the one form's complex products) and passes their values;
 * this does the rest of ModalSolution._general's (or _simple's) IEEE operations in the same order,
 * then _energy_terms' and numpy's sum of each row (numpy_sum, checked at load), the books from the
 * batch's first row, the segment's start:
 *
 *   general, underdamped j:  u = e (A cos + B sin),  u' = e (CA cos + CB sin)
 *            overdamped j:   u = A e1 + B e2,        u' = (A r1) e1 + (B r2) e2
 *            both:           int q = a s + (0.5 b) s s + -((u' + c u) - k0) / w2,
 *                            q = a + b s + u,  q' = b + u'
 *            rigid free:     q = q0 + v0 s + f0 s^2 / 2 + f1 s^3 / 6 (and its rate, integral)
 *   one form:                q = p0 + s (p1 + s (p2 + s p3)) + u, ... (_simple)
 *   books:  diss = -(0.5 (V^2 - v0^2) + 0.5 w2 (Q^2 - q0^2)) + ((f0 + f1 s) Q - f0 q0) - f1 IQ,
 *           work = ((fe0 + f1 s) Q - fe0 q0) - f1 IQ,  summed over the modes.
 * --------------------------------------------------------------------------------------------- */
typedef struct {
    int m, simple, cubic, nu, no, nr;
    const int *iu, *io, *ir;   /* general: the modes of the underdamped, overdamped, rigid free */
    const double *uc;          /* nu x 9: a, b, A, B, CA, CB, c, k0, w2 */
    const double *oc;          /* no x 9: a, b, A, B, A r1, B r2, c, k0, w2 */
    const double *rc;          /* nr x 4: q0, v0, f0, f1 */
    const double *sp;          /* one form, 12 x m: p0, p1, p2, p3, 2 p2, 3 p3, c, k0, 1/w2, p1/2, p2/3, p3/4 */
    const double *en;          /* 4 x m: f0, f1, fe0, w2 */
} ds_modal;

/* k rows at s (k), the first the segment's start (s = 0, as the reference evaluates [0, s...]):
 * general: T1 = e^(rates s) (k x (nu + 2 no)), T2, T3 = cos, sin (k x nu); one form: T1, T2 = u,
 * u' (k x m); S3, S4 = numpy's s**3, s**4 (k; general with rigid modes).  Q, V (k x m); D, W (k;
 * the books of rows 1.. k - 1 from row 0, D[0] = W[0] = 0).  Returns 0, or -1 (more than 128
 * modes). */
int ds_modal_rows(const ds_modal *M, int k, const double *s, const double *T1, const double *T2,
                  const double *T3, const double *S3, const double *S4, double *Q, double *V, double *D, double *W)
{
    const int m = M->m;
    double iq[128], dd[128], ww[128];
    if (m > 128) return -1;
    const double *q0 = Q, *v0 = V, *f0 = M->en, *f1 = f0 + m, *fe0 = f1 + m, *w2 = fe0 + m;
    for (int r = 0; r < k; r++) {
        const double sr = s[r];
        double *q = Q + (long)r * m, *qd = V + (long)r * m;
        if (M->simple) {
            const double *u = T1 + (long)r * m, *ud = T2 + (long)r * m, *P = M->sp;
            for (int i = 0; i < m; i++) {
                const double p0 = P[i], p1 = P[m + i], p2 = P[2 * m + i], p3 = P[3 * m + i];
                double iu = -((ud[i] + P[6 * m + i] * u[i]) - P[7 * m + i]) * P[8 * m + i];
                if (M->cubic) {
                    q[i] = p0 + sr * (p1 + sr * (p2 + sr * p3)) + u[i];
                    qd[i] = p1 + sr * (P[4 * m + i] + sr * P[5 * m + i]) + ud[i];
                    iq[i] = sr * (p0 + sr * (P[9 * m + i] + sr * (P[10 * m + i] + sr * P[11 * m + i]))) + iu;
                } else {
                    q[i] = p0 + sr * p1 + u[i];
                    qd[i] = p1 + ud[i];
                    iq[i] = sr * (p0 + sr * P[9 * m + i]) + iu;
                }
            }
        } else {
            const int ne = M->nu + 2 * M->no;
            const double *e = T1 + (long)r * ne, *cs = T2 + (long)r * M->nu, *sn = T3 + (long)r * M->nu;
            for (int j = 0; j < M->nu; j++) {
                const double *C = M->uc + 9 * j;
                const int i = M->iu[j];
                double u = e[j] * (C[2] * cs[j] + C[3] * sn[j]), ud = e[j] * (C[4] * cs[j] + C[5] * sn[j]);
                iq[i] = C[0] * sr + 0.5 * C[1] * sr * sr + -((ud + C[6] * u) - C[7]) / C[8];
                q[i] = C[0] + C[1] * sr + u;
                qd[i] = C[1] + ud;
            }
            for (int j = 0; j < M->no; j++) {
                const double *C = M->oc + 9 * j, e1 = e[M->nu + j], e2 = e[M->nu + M->no + j];
                const int i = M->io[j];
                double u = C[2] * e1 + C[3] * e2, ud = C[4] * e1 + C[5] * e2;
                iq[i] = C[0] * sr + 0.5 * C[1] * sr * sr + -((ud + C[6] * u) - C[7]) / C[8];
                q[i] = C[0] + C[1] * sr + u;
                qd[i] = C[1] + ud;
            }
            if (M->nr) {
                const double s2 = sr * sr, s3 = S3[r], s4 = S4[r];
                for (int j = 0; j < M->nr; j++) {
                    const double *C = M->rc + 4 * j;
                    const int i = M->ir[j];
                    q[i] = C[0] + C[1] * sr + C[2] * s2 / 2 + C[3] * s3 / 6;
                    qd[i] = C[1] + C[2] * sr + C[3] * s2 / 2;
                    iq[i] = C[0] * sr + C[1] * s2 / 2 + C[2] * s3 / 6 + C[3] * s4 / 24;
                }
            }
        }
        if (r == 0) { /* the start: q0, v0 of the books */
            D[0] = W[0] = 0.0;
            continue;
        }
        for (int i = 0; i < m; i++) {
            const double Qi = q[i], Vi = qd[i];
            double stored = 0.5 * (Vi * Vi - v0[i] * v0[i]) + 0.5 * w2[i] * (Qi * Qi - q0[i] * q0[i]);
            dd[i] = -stored + ((f0[i] + f1[i] * sr) * Qi - f0[i] * q0[i]) - f1[i] * iq[i];
            ww[i] = ((fe0[i] + f1[i] * sr) * Qi - fe0[i] * q0[i]) - f1[i] * iq[i];
        }
        D[r] = numpy_sum(dd, m);
        W[r] = numpy_sum(ww, m);
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------------
 * The exact method whole, compiled (ds_exact_run): ExactModalSolver.advance_through of a run without
 * a load table, held load or work limit, with modes that are underdamped, overdamped or rigid and
 * undamped, and no "inside the stop" rule (droopstop.solvers.exact; droopstop.kernel.ExactRun
 * decides), in one call from output time to output time, event to event:
 *
 *   segment  ModalSolution.__init__'s coefficients of the closed form from (x0, v0, f0 = f, f1 = 0)
 *   step     _step_impl's windows (anchored at the phase start, WINDOW_SAMPLES samples of the finest
 *            spacing), each event's _search through _scan: the compiled window (ds_exact_scan,
 *            certified) or the reference's own samples and candidates (_samples, _candidates,
 *            hermite_extremum), _follow's subdivision (8 levels of 9 samples) and _refine
 *            (droopstop.events.locate: scipy's brentq, then 80 nudges)
 *   event    _close (the books of the segment from the rows at [0, s]), the switch (ds_switch, when
 *            Python has verified it; else the call returns for Python's), _start_phase, the record
 *   outputs  at each output time the state and books of point(): the rows at [0, t - tau]
 *
 * The reference's numbers, bit for bit: the same IEEE operations in the same order, numpy's BLAS
 * for its "@" (dot1, matvec_rows), numpy's pairwise row sums (numpy_sum), and libm's exp, cos,
 * sin, cexp, hypot and pow with numpy's complex product (x_cmul), which droopstop.kernel uses only
 * where it has found them to be numpy's on this machine (ExactRun's self-test; else the reference
 * runs).
 * --------------------------------------------------------------------------------------------- */
#define X_WINDOW 1024 /* exact.py's WINDOW_SAMPLES */
#define X_MAXM 128
#define X_NUDGES 80   /* droopstop.events.NUDGES */

/* numpy's complex product here: 1 when it fuses (FMA: re = fma(ar, br, -(ai bi)), im = fma(ar, bi,
 * ai br)), 0 when plain; set once by droopstop.kernel (ds_exact_configure) after its self-test */
static int x_fused = 0;

void ds_exact_configure(int fused) { x_fused = fused; }

/* the complex number (re, im) exactly (re + I im would add 0 im to re: -0 + +0 is +0) */
static double complex x_complex(double re, double im)
{
    double complex z;
    memcpy(&z, (double[2]){re, im}, sizeof z);
    return z;
}

static void x_cmul(double ar, double ai, double br, double bi, double *re, double *im)
{
    if (x_fused) {
        *re = fma(ar, br, -(ai * bi));
        *im = fma(ar, bi, ai * br);
    } else {
        *re = ar * br - ai * bi;
        *im = ar * bi + ai * br;
    }
}

/* the self-test's probes: fn 0 exp, 1 cos, 2 sin, 3 x**3, 4 x**4, 5 hypot(x, y), 6 cexp (re, im
 * of x + i y; out 2n), 7 the complex product of (x, y) pairs (a = x[2k], x[2k+1]; b = y[...]) */
void ds_exact_probe(int fn, const double *x, const double *y, int n, double *out)
{
    for (int k = 0; k < n; k++) {
        switch (fn) {
        case 0: out[k] = exp(x[k]); break;
        case 1: out[k] = cos(x[k]); break;
        case 2: out[k] = sin(x[k]); break;
        case 3: out[k] = libm_pow(x[k], 3.0); break;
        case 4: out[k] = libm_pow(x[k], 4.0); break;
        case 5: out[k] = hypot(x[k], y[k]); break;
        case 6: {
            double complex z = cexp(x_complex(x[k], y[k]));
            out[2 * k] = creal(z);
            out[2 * k + 1] = cimag(z);
            break;
        }
        default: x_cmul(x[2 * k], x[2 * k + 1], y[2 * k], y[2 * k + 1], out + 2 * k, out + 2 * k + 1);
        }
    }
}

typedef struct {
    int m, simple, n_ev, nu, no, nr;
    const int *iu, *io, *ir;           /* the modes of the underdamped, overdamped, rigid free */
    const int *pos;                    /* m: omega > 0 */
    const double *c, *wp2, *w2, *f;    /* m: 2 zeta omega, where(pos, omega, 1)^2, omega^2, the load */
    const double *sig;                 /* m: c / 2 */
    const double *wd, *w4;             /* nu: damped frequencies, omega^4 (ModalStructure) */
    const double *r1, *r2, *r21, *r14, *r24; /* no */
    const double *lre, *lim, *S, *W, *inv_w2; /* m (the one form): lambda, its -Re and Im, 1/omega^2 */
    const double *const *E;            /* n_ev: the events' rows (their own arrays, see dot1) */
    const double *eoff, *spacing;      /* n_ev: offsets; the search spacing [s] (_spacing) */
    const int *falling, *target, *contact; /* n_ev: direction, the status after, 1 for a contact */
    const ds_sw *const *sw;            /* n_ev: the switch (ds_switch) to the target, or NULL */
    double horizon;                    /* the search window [s] (_horizon) */
} ds_xphase;

/* one segment: the closed form from tau (ModalSolution), its rows' operands (ds_modal) and per
 * event the compiled scan's gap (ds_xscan), its g4 and g(0) */
typedef struct {
    const ds_xphase *ph;
    int m, cubic;
    double a_[X_MAXM], b[X_MAXM], m4[X_MAXM];
    double uc[9 * X_MAXM], oc[9 * X_MAXM], rc[4 * X_MAXM], sp[12 * X_MAXM], en[4 * X_MAXM];
    double rates[X_MAXM + X_MAXM], wdu[X_MAXM]; /* general: e^(rates s), cos/sin (wd s) */
    double a0r[X_MAXM], a0i[X_MAXM], a1r[X_MAXM], a1i[X_MAXM]; /* the one form's amplitudes */
    ds_modal M;
    /* the compiled scan's terms (ModalSolution.terms, ExactScan.prepare) */
    int nt, tmode[2 * X_MAXM];
    double tlre[2 * X_MAXM], tlim[2 * X_MAXM], tar[2 * X_MAXM], tai[2 * X_MAXM], tbr[2 * X_MAXM], tbi[2 * X_MAXM];
    double PP[7 * X_MAXM];
    int t0_ok;                         /* t0: x_tvals at s = 0 (x_at's first row), made */
    double t0[3 * X_MAXM + 2];
} ds_xseg;

typedef struct {
    /* the solver's state, in and out */
    int contact, n_contacts, n_releases;
    double t, tau, searched, dissipated, impact_loss, external_work, last_contact;
    long n_steps, n_samples, n_windows, n_uncertain; /* (the last two: the compiled scan's) */
    double *x0, *v0;                   /* X_MAXM each: the phase start's state */
    /* the output times' rows: t, status, diss, loss, work, n_contacts, last contact, x (mx), v (mx) */
    int i, n_times, mx;
    double *rows;
    /* the events taken: t, the status before, the event's index, hinge rate, jump, 1 where the
     * reference's time is a numpy scalar (6 each) */
    int n_events, ev_cap;
    double *events;
    /* why the call returned: 0 every output time done, 1 an event for Python to switch and record
     * (pending: its index; px, pv: x and v at it; the books closed, t its time; no switch compiled
     * for it, or the events' buffer full), 2 the rest is the reference's (the state as of the
     * step's start: a time it refuses, or a failure it raises or reports) */
    int why, pending, t_np;            /* (t_np: the last event's time is a numpy scalar) */
    double *px, *pv;                   /* X_MAXM each */
} ds_xrun;

typedef struct {
    const ds_phase *fn;                /* BLAS and brentq */
    const ds_xphase *const *phases;    /* by status */
    int n_status;
    ds_xrun *run;
    ds_xseg seg;
    double *work, *sw_work;            /* scratch: samples (see ds_exact_run); the switch's */
    int key_ok, key_hit, key_ev;       /* the last window's (searched, w_end) and its first event */
    double key_a, key_b, key_s;
    int have_const[64];
    double g4[64], g_start[64];
    ds_xscan xs[64];
    double xsbuf[64][8 * 2 * X_MAXM];
    int fail;                          /* a reference exception (brentq's) or NaN: the rest is the reference's */
    int ev;                            /* the event refined */
    int r_np, key_np;                  /* the refined time is a numpy scalar in the reference (below) */
} ds_xctx;

/* one term of the compiled scan's closed form (ModalSolution.terms): its rate lambda, the
 * amplitudes of q and q' and its mode */
static void x_term(ds_xseg *g, int *t, double lre, double lim, double ar, double ai, double br, double bi, int mode)
{
    const int k = (*t)++;
    g->tlre[k] = lre, g->tlim[k] = lim, g->tar[k] = ar, g->tai[k] = ai, g->tbr[k] = br, g->tbi[k] = bi;
    g->tmode[k] = mode;
}

/* ModalSolution.__init__, _point_plan, batch_operands and ExactModalSolver._batch's books (en) for
 * the segment from q0, v0 with f0 = the phase's load, f1 = 0 */
static void x_segment(ds_xctx *X, const ds_xphase *ph, const double *q0, const double *v0)
{
    ds_xseg *g = &X->seg;
    const int m = ph->m;
    g->ph = ph;
    g->m = m;
    double u0[X_MAXM], ud0[X_MAXM], f1[X_MAXM];
    for (int i = 0; i < m; i++) {
        f1[i] = 0.0;
        double b = f1[i] / ph->wp2[i], a = (ph->f[i] - ph->c[i] * b) / ph->wp2[i];
        g->b[i] = ph->pos[i] ? b : 0.0;
        g->a_[i] = ph->pos[i] ? a : 0.0;
        u0[i] = q0[i] - g->a_[i];
        ud0[i] = v0[i] - g->b[i];
        g->m4[i] = 0.0;
        g->en[i] = ph->f[i];
        g->en[m + i] = f1[i];
        g->en[2 * m + i] = ph->f[i] - ph->f[i];
        g->en[3 * m + i] = ph->w2[i];
    }
    double A[X_MAXM], B[X_MAXM];
    for (int j = 0; j < ph->nu; j++) {
        const int i = ph->iu[j];
        A[j] = u0[i];
        B[j] = (ud0[i] + ph->sig[i] * u0[i]) / ph->wd[j];
        g->m4[i] = ph->w4[j] * hypot(A[j], B[j]);
    }
    double Ao[X_MAXM], Bo[X_MAXM];
    for (int j = 0; j < ph->no; j++) {
        const int i = ph->io[j];
        Bo[j] = (ud0[i] - ph->r1[j] * u0[i]) / ph->r21[j];
        Ao[j] = u0[i] - Bo[j];
        g->m4[i] = ph->r14[j] * fabs(u0[i] - Bo[j]) + ph->r24[j] * fabs(Bo[j]);
    }
    ds_modal *M = &g->M;
    memset(M, 0, sizeof(*M));
    M->m = m;
    M->en = g->en;
    double *P = g->PP; /* P (4 x m) then Pd (3 x m): the terms' polynomials */
    for (int k = 0; k < 7 * m; k++) P[k] = 0.0;
    if (ph->simple) {
        double Af[X_MAXM], Bf[X_MAXM];
        for (int i = 0; i < m; i++) Af[i] = Bf[i] = 0.0;
        for (int j = 0; j < ph->nu; j++) {
            const int i = ph->iu[j];
            P[i] = g->a_[i];
            P[m + i] = g->b[i];
            Af[i] = A[j];
            Bf[i] = B[j];
        }
        for (int j = 0; j < ph->nr; j++) {
            const int i = ph->ir[j];
            P[i] = q0[i];
            P[m + i] = v0[i];
            P[2 * m + i] = ph->f[i] / 2;
            P[3 * m + i] = f1[i] / 6;
        }
        g->cubic = 0;
        for (int k = 2 * m; k < 4 * m; k++) g->cubic |= P[k] != 0;
        double *sp = g->sp;
        for (int i = 0; i < m; i++) {
            /* amp = (A - 1j B, (-S A + W B) - 1j (-S B - W A)) in numpy's complex arithmetic: 1j * y =
             * (0 y - 1 0, 0 0 + 1 y) (the fused form gives the same), a float x the complex (x, +0) */
            const double S = ph->S[i], W = ph->W[i], X1 = -S * Af[i] + W * Bf[i], Y1 = -S * Bf[i] - W * Af[i];
            g->a0r[i] = Af[i] - (0.0 * Bf[i] - 0.0);
            g->a0i[i] = 0.0 - (0.0 + Bf[i]);
            g->a1r[i] = X1 - (0.0 * Y1 - 0.0);
            g->a1i[i] = 0.0 - (0.0 + Y1);
            const double p1 = P[m + i], p2 = P[2 * m + i], p3 = P[3 * m + i];
            sp[i] = P[i];
            sp[m + i] = p1;
            sp[2 * m + i] = p2;
            sp[3 * m + i] = p3;
            sp[4 * m + i] = 2 * p2;
            sp[5 * m + i] = 3 * p3;
            sp[6 * m + i] = ph->c[i];
            sp[7 * m + i] = X1 + ph->c[i] * Af[i]; /* ud0 + c u0 of the one form's u0 = A, u0' */
            sp[8 * m + i] = ph->inv_w2[i];
            sp[9 * m + i] = p1 / 2;
            sp[10 * m + i] = p2 / 3;
            sp[11 * m + i] = p3 / 4;
        }
        int t = 0; /* the terms: every mode */
        for (int i = 0; i < m; i++) x_term(g, &t, ph->lre[i], ph->lim[i], g->a0r[i], g->a0i[i], g->a1r[i], g->a1i[i], i);
        g->nt = t;
        M->simple = 1;
        M->cubic = g->cubic;
        M->sp = sp;
    } else {
        int t = 0;
        for (int j = 0; j < ph->nu; j++) {
            const int i = ph->iu[j];
            const double sg = ph->sig[i], wd = ph->wd[j];
            double *C = g->uc + 9 * j;
            C[0] = g->a_[i];
            C[1] = g->b[i];
            C[2] = A[j];
            C[3] = B[j];
            C[4] = -sg * A[j] + wd * B[j];
            C[5] = -sg * B[j] - wd * A[j];
            C[6] = ph->c[i];
            C[7] = ud0[i] + ph->c[i] * u0[i];
            C[8] = ph->w2[i];
            g->rates[j] = -sg;
            g->wdu[j] = wd;
            x_term(g, &t, -sg, wd, A[j], -B[j], C[4], -C[5], i);
        }
        for (int j = 0; j < ph->no; j++) {
            const int i = ph->io[j];
            double *C = g->oc + 9 * j;
            C[0] = g->a_[i];
            C[1] = g->b[i];
            C[2] = Ao[j];
            C[3] = Bo[j];
            C[4] = Ao[j] * ph->r1[j];
            C[5] = Bo[j] * ph->r2[j];
            C[6] = ph->c[i];
            C[7] = ud0[i] + ph->c[i] * u0[i];
            C[8] = ph->w2[i];
            g->rates[ph->nu + j] = ph->r1[j];
            g->rates[ph->nu + ph->no + j] = ph->r2[j];
        }
        for (int r = 0; r < 2; r++) /* (each overdamped mode's two rates: the r1 terms, then the r2) */
            for (int j = 0; j < ph->no; j++) {
                const double *C = g->oc + 9 * j;
                x_term(g, &t, r ? ph->r2[j] : ph->r1[j], 0.0, C[2 + r], 0.0, C[4 + r], 0.0, ph->io[j]);
            }
        g->nt = t;
        for (int j = 0; j < ph->nu + ph->no; j++) {
            const int i = j < ph->nu ? ph->iu[j] : ph->io[j - ph->nu];
            P[i] = g->a_[i];
            P[m + i] = g->b[i];
        }
        for (int j = 0; j < ph->nr; j++) {
            const int i = ph->ir[j];
            double *C = g->rc + 4 * j;
            C[0] = q0[i];
            C[1] = v0[i];
            C[2] = ph->f[i];
            C[3] = f1[i];
            P[i] = q0[i];
            P[m + i] = v0[i];
            P[2 * m + i] = ph->f[i] / 2;
            P[3 * m + i] = f1[i] / 6;
        }
        M->nu = ph->nu;
        M->no = ph->no;
        M->nr = ph->nr;
        M->iu = ph->iu;
        M->io = ph->io;
        M->ir = ph->ir;
        M->uc = g->uc;
        M->oc = g->oc;
        M->rc = g->rc;
    }
    for (int i = 0; i < m; i++) { /* Pd = P1, 2 P2, 3 P3 */
        P[4 * m + i] = P[m + i];
        P[5 * m + i] = 2 * P[2 * m + i];
        P[6 * m + i] = 3 * P[3 * m + i];
    }
    for (int e = 0; e < ph->n_ev && e < 64; e++) X->have_const[e] = 0;
    X->key_ok = 0;
    g->t0_ok = 0;
}

/* the values at s of the functions whose rounding is libm's (ModalSolution.batch_values'), one
 * row of each block: the one form u, u' (T1, T2: m each); the general form e^(rates s) (T1: nu +
 * 2 no), cos, sin of wd s (T2, T3: nu), s**3, s**4 (S3, S4) */
static void x_tvals(const ds_xseg *g, double s, double *T1, double *T2, double *T3, double *S3, double *S4)
{
    const ds_xphase *ph = g->ph;
    if (ph->simple) {
        for (int i = 0; i < g->m; i++) {
            double zr, zi, ur, ui;
            x_cmul(ph->lre[i], ph->lim[i], s, 0.0, &zr, &zi); /* lambda * s */
            double complex z = cexp(x_complex(zr, zi));
            x_cmul(g->a0r[i], g->a0i[i], creal(z), cimag(z), &ur, &ui);
            T1[i] = ur;
            x_cmul(g->a1r[i], g->a1i[i], creal(z), cimag(z), &ur, &ui);
            T2[i] = ur;
        }
        return;
    }
    const int ne = ph->nu + 2 * ph->no;
    for (int j = 0; j < ne; j++) T1[j] = exp(g->rates[j] * s);
    for (int j = 0; j < ph->nu; j++) {
        double w = g->wdu[j] * s;
        T2[j] = cos(w);
        T3[j] = sin(w);
    }
    if (ph->nr) {
        *S3 = libm_pow(s, 3.0);
        *S4 = libm_pow(s, 4.0);
    }
}

/* the sizes of a row of x_tvals' blocks: T1, T2, T3 */
static void x_widths(const ds_xphase *ph, int *w1, int *w2, int *w3)
{
    *w1 = ph->simple ? ph->m : ph->nu + 2 * ph->no;
    *w2 = ph->simple ? ph->m : ph->nu;
    *w3 = ph->simple ? 0 : ph->nu;
}

/* the rows of q, q' (k x m) and the books (k) at the times s (k; s[0] = 0 for the books): the values
 * of ExactScan.rows (batch_values' functions by libm, then ds_modal_rows).  tv: scratch of
 * k (3 m + 2) + 2 doubles.  first: the first row's values given (x_tvals' blocks' rows, see x_at), or
 * NULL */
static void x_rows(ds_xctx *X, int k, const double *s, double *Q, double *V, double *D, double *Wk, double *tv,
                   const double *first)
{
    ds_xseg *g = &X->seg;
    int w1, w2, w3;
    x_widths(g->ph, &w1, &w2, &w3);
    double *T1 = tv, *T2 = T1 + (long)k * w1, *T3 = T2 + (long)k * w2, *S3 = T3 + (long)k * w3, *S4 = S3 + k;
    for (int r = 0; r < k; r++) {
        if (r == 0 && first) {
            memcpy(T1, first, sizeof(double) * w1);
            memcpy(T2, first + w1, sizeof(double) * w2);
            memcpy(T3, first + w1 + w2, sizeof(double) * w3);
            S3[0] = first[w1 + w2 + w3];
            S4[0] = first[w1 + w2 + w3 + 1];
            continue;
        }
        x_tvals(g, s[r], T1 + (long)r * w1, T2 + (long)r * w2, T3 + (long)r * w3, S3 + r, S4 + r);
    }
    ds_modal_rows(&g->M, k, s, T1, T2, w3 ? T3 : NULL, S3, S4, Q, V, D, Wk);
}

/* the gap of event e at s (the reference's g: q_point(s) @ row + off) */
static double x_gap(ds_xctx *X, int e, double s)
{
    const ds_xphase *ph = X->seg.ph;
    const int m = X->seg.m;
    double buf[2 * X_MAXM + 2], vb[X_MAXM + 2], tv[2 * X_MAXM + 2 * X_MAXM + 8], D, Wk;
    double *q = aligned(buf), sv = s;
    x_rows(X, 1, &sv, q, aligned(vb), &D, &Wk, tv, NULL);
    return dot1(X->fn, q, ph->E[e], m) + ph->eoff[e];
}

static double x_refine_fun(double s, void *arg)
{
    ds_xctx *X = (ds_xctx *)arg;
    double g = x_gap(X, X->ev, s);
    if (isnan(g)) X->fail = 1; /* (the reference's brentq raises) */
    return g;
}

/* _refine: droopstop.events.locate on [a, b] with happened(r) = fired(falling, ga, g(r)); -1 on a
 * failure (X->fail) */
static double x_refine(ds_xctx *X, int e, double a, double b, double ga)
{
    const ds_xphase *ph = X->seg.ph;
    X->ev = e;
    double big = b < 1e-300 ? 1e-300 : b, xtol = 1e-15 * big;
    ds_zeros_out info = {0, 0, 0, 0.0};
    double r = X->fn->brentq(x_refine_fun, a, b, X, xtol, 4 * DS_EPS, 200, &info);
    if (info.error_num != 0 || X->fail) {
        X->fail = 1;
        return -1.0;
    }
    /* (the reference's time is a numpy scalar where its arithmetic made one: the bracket's ends are
     * the samples' array's; brentq returns a float; Python's max and min return their first
     * argument unless the second is strictly beyond it.  An event's time keeps that type) */
    const int np_xtol = !(1e-300 > b);
    double ar = fabs(r) * 4 * DS_EPS, step = xtol > ar ? xtol : ar; /* (Python's max(a, xtol)) */
    const int np_step = xtol > ar && np_xtol;
    int np_r = 0;
    for (int k = 0; k < X_NUDGES; k++) {
        double gr = x_gap(X, e, r);
        if (isnan(gr)) {
            X->fail = 1;
            return -1.0;
        }
        if (fired(ph->falling[e], ga, gr)) {
            X->r_np = np_r;
            return r;
        }
        if (r + step < b) { /* (min(hi, r + step)) */
            r = r + step;
            np_r = np_r || np_step;
        } else {
            r = b;
            np_r = 1;
        }
        step *= 2;
    }
    X->r_np = 1;
    return b;
}

/* hermite_extremum of one interval (its vectorised arithmetic, element by element) */
static double x_hermite_ext(double ga, double gb, double da, double db, double d, int falling)
{
    const double p0 = ga, p1 = gb, m0 = da * d, m1 = db * d;
    const double a = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1, b = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1, c = m0;
    double ext = falling ? (ga <= gb || isnan(ga) ? ga : gb) : (ga >= gb || isnan(ga) ? ga : gb);
    const double disc = b * b - 4 * a * c;
    const int ok = disc >= 0, big_a = fabs(a) > 1e-300, big_b = fabs(b) > 1e-300;
    const double sq = sqrt(ok ? disc : 0.0);
    for (int k = 0; k < 2; k++) {
        const double sgn = k == 0 ? -1.0 : 1.0;
        double t = big_a ? (-b + sgn * sq) / (2 * a) : (big_b ? -c / b : -1.0);
        const int inside = ok && t > 0 && t < 1;
        if (!inside) t = 0.0;
        const double t2 = t * t, t3 = t * t * t;
        const double p = (2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * m1;
        if (inside) { /* np.minimum / np.maximum: NaN propagates */
            if (falling) ext = (ext <= p || isnan(ext)) ? ext : p;
            else ext = (ext >= p || isnan(ext)) ? ext : p;
        }
    }
    return ext;
}

static double x_scan(ds_xctx *X, int e, const double *s, int ns, int depth, double d, double *work);

/* _follow: the first event in the candidate intervals (refined, or scanned again on 9 samples) */
static double x_follow(ds_xctx *X, int e, const double *s, const int *cand, int nc, double ga, int depth,
                       double *work)
{
    for (int k = 0; k < nc; k++) {
        const int c = cand[k], i = c >> 1;
        const double a = s[i], b = s[i + 1];
        if (c & 1) return x_refine(X, e, a, b, ga);
        const double big = b < 1e-300 ? 1e-300 : b;
        if (depth < 8 && b - a > 1e-13 * big) {
            double sub[9]; /* np.linspace(a, b, 9) */
            const double delta = b - a, step = delta / 8;
            for (int j = 0; j < 9; j++) sub[j] = step == 0 ? (double)j / 8 * delta + a : (double)j * step + a;
            sub[8] = b;
            double hit = x_scan(X, e, sub, 9, depth + 1, (b - a) / 8, work);
            if (hit >= 0.0 || X->fail) return hit;
        }
    }
    return -1.0;
}

/* _event_constants (g4 = |row| . m4, g(0)) and the compiled scan's gap (ExactScan.prepare) of e */
static void x_constants(ds_xctx *X, int e)
{
    ds_xseg *g = &X->seg;
    const ds_xphase *ph = g->ph;
    const int m = g->m, nt = g->nt;
    const double *row = ph->E[e];
    double buf[X_MAXM + 2], *ar = aligned(buf);
    for (int i = 0; i < m; i++) ar[i] = fabs(row[i]);
    X->g4[e] = dot1(X->fn, ar, g->m4, m);
    X->g_start[e] = x_gap(X, e, 0.0);
    double *b = X->xsbuf[e];
    for (int t = 0; t < nt; t++) {
        const double r = row[g->tmode[t]], rr = fabs(r);
        const double size = fabs(g->tar[t]) + fabs(g->tai[t]);
        b[t] = g->tlre[t];
        b[nt + t] = g->tlim[t];
        b[2 * nt + t] = g->tar[t] * r;
        b[3 * nt + t] = g->tai[t] * r;
        b[4 * nt + t] = g->tbr[t] * r;
        b[5 * nt + t] = g->tbi[t] * r;
        b[6 * nt + t] = size * rr;
        b[7 * nt + t] = (fabs(g->tbr[t]) + fabs(g->tbi[t]) + hypot(g->tlre[t], g->tlim[t]) * size) * rr;
    }
    ds_xscan *x = &X->xs[e];
    x->nt = nt;
    x->m = m;
    x->falling = ph->falling[e];
    x->lre = b, x->lim = b + nt, x->are = b + 2 * nt, x->aim = b + 3 * nt;
    x->bre = b + 4 * nt, x->bim = b + 5 * nt, x->amag = b + 6 * nt, x->bmag = b + 7 * nt;
    double pg[7], ag[7];
    for (int k = 0; k < 7; k++) {
        double p = 0.0, q = 0.0;
        for (int i = 0; i < m; i++) {
            p += g->PP[k * m + i] * row[i];
            q += fabs(g->PP[k * m + i]) * fabs(row[i]);
        }
        pg[k] = p;
        ag[k] = q;
    }
    pg[0] += ph->eoff[e];
    ag[0] += fabs(ph->eoff[e]);
    for (int k = 0; k < 4; k++) x->pg[k] = pg[k], x->ag[k] = ag[k];
    for (int k = 0; k < 3; k++) x->pd[k] = pg[4 + k], x->ad[k] = ag[4 + k];
    X->have_const[e] = 1;
}

/* _scan: the first crossing on the samples s (ns), suspicious intervals subdivided; -1 none */
static double x_scan(ds_xctx *X, int e, const double *s, int ns, int depth, double d, double *work)
{
    const ds_xphase *ph = X->seg.ph;
    const int m = X->seg.m, falling = ph->falling[e];
    X->run->n_samples += ns;
    int *cand = (int *)work; /* ns ints, then the samples' arrays */
    double *rest = work + (ns + 1) / 2 + 2;
    double ga = 0.0;
    int nc = ds_exact_scan(&X->xs[e], s, ns, d, X->g_start[e], X->g4[e], cand, &ga);
    X->run->n_windows++;
    if (nc < 0) {
        X->run->n_uncertain++; /* not certain: the reference's samples and candidates */
        double *Q = aligned(rest), *V = aligned(Q + (long)ns * m), *gv = aligned(V + (long)ns * m);
        double *dv = aligned(gv + ns), *Dk = aligned(dv + ns), *Wk = Dk + ns, *tv = Wk + ns;
        x_rows(X, ns, s, Q, V, Dk, Wk, tv, NULL);
        matvec_rows(X->fn, Q, 0, ns, m, m, ph->E[e], gv);
        matvec_rows(X->fn, V, 0, ns, m, m, ph->E[e], dv);
        for (int j = 0; j < ns; j++) gv[j] = gv[j] + ph->eoff[e];
        if (s[0] == 0.0) gv[0] = X->g_start[e];
        nc = 0;
        for (int i = 0; i + 1 < ns; i++) {
            const double a = gv[i], b = gv[i + 1];
            const int crossed = fired(falling, a, b), safe = falling ? a > 0 : a <= 0;
            int susp = 0;
            if (!crossed && safe) {
                const double h = s[i + 1] - s[i], err = X->g4[e] * libm_pow(h, 4.0) / 384.0;
                const double ext = x_hermite_ext(a, b, dv[i], dv[i + 1], h, falling);
                susp = falling ? ext - err <= 0 : ext + err > 0;
            }
            if (crossed) {
                cand[nc++] = 2 * i + 1;
                break;
            }
            if (susp) cand[nc++] = 2 * i;
        }
        ga = nc ? gv[cand[nc - 1] >> 1] : 0.0;
    }
    /* (the subdivisions' scratch after this window's candidates) */
    return x_follow(X, e, s, cand, nc, ga, depth, rest + 16);
}

/* _search: the first time in (s_lo, s_hi] where e fires, or -1 */
static double x_search(ds_xctx *X, int e, double s_lo, double s_hi)
{
    const ds_xphase *ph = X->seg.ph;
    const double d = ph->spacing[e];
    if (!X->have_const[e]) x_constants(X, e);
    const double k0 = floor(s_lo / d), k1 = ceil(s_hi / d);
    double *s = aligned(X->work);
    for (double ka = k0; ka < k1; ka += X_WINDOW) {
        const double kb = ka + X_WINDOW < k1 ? ka + X_WINDOW : k1;
        const int ns = (int)(kb - ka) + 1;
        for (int j = 0; j < ns; j++) s[j] = (ka + j) * d;
        if (s_lo > s[0]) s[0] = s_lo;
        if (kb == k1 && s_hi < s[ns - 1]) s[ns - 1] = s_hi;
        double hit = x_scan(X, e, s, ns, 0, d, s + X_WINDOW + 2);
        if (X->fail) return -1.0;
        if (hit >= 0.0) return hit;
    }
    return -1.0;
}

/* the point at s after tau: x, v (m) and the books over [tau, tau + s] (_at: the rows at [0, s]; the
 * values at 0 the segment's, made once) */
static void x_at(ds_xctx *X, double s, double *x, double *v, double *d, double *wk)
{
    ds_xseg *g = &X->seg;
    const int m = g->m;
    double sv[2] = {0.0, s}, Q[2 * X_MAXM], V[2 * X_MAXM], D[2], W[2];
    double tv[2 * (4 * X_MAXM + 8)];
    if (!g->t0_ok) {
        int w1, w2, w3;
        x_widths(g->ph, &w1, &w2, &w3);
        x_tvals(g, 0.0, g->t0, g->t0 + w1, g->t0 + w1 + w2, g->t0 + w1 + w2 + w3, g->t0 + w1 + w2 + w3 + 1);
        g->t0_ok = 1;
    }
    x_rows(X, 2, sv, Q, V, D, W, tv, g->t0);
    memcpy(x, Q + m, sizeof(double) * m);
    memcpy(v, V + m, sizeof(double) * m);
    *d = D[1];
    *wk = W[1];
}

static void x_start_phase(ds_xctx *X, int status, double tau, const double *x, const double *v)
{
    ds_xrun *R = X->run;
    R->contact = status;
    R->tau = tau;
    memcpy(R->x0, x, sizeof(double) * X->phases[status]->m);
    memcpy(R->v0, v, sizeof(double) * X->phases[status]->m);
    R->searched = tau;
    x_segment(X, X->phases[status], R->x0, R->v0);
}

/* _step_impl(h): 0 a plain step (or an event taken), 1 an event left for Python's switch, 2 a failure */
static int x_step(ds_xctx *X, double h)
{
    ds_xrun *R = X->run;
    const double t_goal = R->t + h;
    for (;;) {
        const ds_xphase *ph = X->seg.ph;
        const double win = ph->horizon;
        const double j = floor((R->searched - R->tau) / win + 1e-12);
        const double w_end = R->tau + (j + 1) * win; /* (the segment never ends: no load table) */
        int hit_e = -1, hit_np = 0;
        double hit_s = 0.0;
        if (X->key_ok && X->key_a == R->searched && X->key_b == w_end) {
            hit_e = X->key_hit ? X->key_ev : -1;
            hit_s = X->key_s;
            hit_np = X->key_np;
        } else {
            const double s_lo = R->searched - R->tau, s_hi = w_end - R->tau;
            for (int e = 0; e < ph->n_ev; e++) {
                X->r_np = 0;
                double s = x_search(X, e, s_lo, s_hi);
                if (X->fail) return 2;
                if (s >= 0.0 && (hit_e < 0 || s < hit_s)) {
                    hit_e = e;
                    hit_s = s;
                    hit_np = X->r_np;
                }
            }
            X->key_ok = 1, X->key_a = R->searched, X->key_b = w_end;
            X->key_hit = hit_e >= 0, X->key_ev = hit_e, X->key_s = hit_s, X->key_np = hit_np;
        }
        if (hit_e >= 0) {
            if (R->tau + hit_s <= t_goal) {
                /* _do_event */
                const int status = R->contact, e = hit_e;
                double d, wk, tv[4 * X_MAXM + 8], *x = aligned(tv), *v = aligned(x + X_MAXM);
                x_at(X, hit_s, x, v, &d, &wk);
                R->dissipated += d;
                R->external_work += wk;
                R->t = R->tau + hit_s;
                const ds_sw *sw = ph->sw[e];
                const int dst = ph->target[e];
                R->t_np = hit_np;
                /* (Python's switch and its record: no compiled switch, a full buffer, or a target
                 * status without its struct) */
                if (sw == NULL || R->n_events >= R->ev_cap || dst >= X->n_status || X->phases[dst] == NULL) {
                    R->pending = e;
                    memcpy(R->px, x, sizeof(double) * X->seg.m);
                    memcpy(R->pv, v, sizeof(double) * X->seg.m);
                    return 1;
                }
                double res[4], sbuf[8 * X_MAXM + 16], *x2 = aligned(sbuf), *v2 = aligned(x2 + X_MAXM);
                if (ds_switch(X->fn, sw, x, v, 0.0, x2, v2, res, X->sw_work) != 0) {
                    R->pending = e;
                    memcpy(R->px, x, sizeof(double) * X->seg.m);
                    memcpy(R->pv, v, sizeof(double) * X->seg.m);
                    return 1;
                }
                x_start_phase(X, dst, R->t, x2, v2);
                /* _record_event */
                const double jump = res[1] - res[2];
                R->impact_loss += jump;
                if (ph->contact[e]) {
                    R->n_contacts++;
                    R->last_contact = R->t;
                } else
                    R->n_releases++;
                double *rec = R->events + 6L * R->n_events++;
                rec[0] = R->t, rec[1] = status, rec[2] = e, rec[3] = res[0], rec[4] = jump, rec[5] = hit_np;
                return 0;
            }
            R->t = t_goal;
            return 0;
        }
        if (w_end >= t_goal) {
            R->t = t_goal;
            return 0;
        }
        R->searched = w_end;
    }
}

/* ExactModalSolver.advance_through from output time run->i on (see above).  ctx: ds_exact_ctx_size()
 * bytes of the caller's (one per solver: the segment's coefficients and the window's cache);
 * phases: the statuses' ds_xphase (NULL where there is none); work: scratch for the samples of one
 * window and its subdivisions (see droopstop.kernel.exact.ExactRun: _work_len); sw_work: the
 * switches' (ds_switch's).  Returns run->why. */
long ds_exact_ctx_size(void) { return (long)sizeof(ds_xctx); }

int ds_exact_run(void *ctx, const ds_phase *fn, const ds_xphase *const *phases, int n_status, ds_xrun *run,
                 const double *times, double *work, double *sw_work)
{
    ds_xctx *X = (ds_xctx *)ctx;
    X->fn = fn, X->phases = phases, X->n_status = n_status, X->run = run, X->work = work, X->sw_work = sw_work;
    X->fail = 0;
    run->why = 0;
    run->pending = -1;
    x_segment(X, phases[run->contact], run->x0, run->v0);
    const int mx = run->mx;
    for (; run->i < run->n_times; run->i++) {
        const double T = times[run->i];
        if (!isfinite(T) || T < run->t - 1e-12 * (fabs(run->t) > 1.0 ? fabs(run->t) : 1.0)) {
            run->why = 2; /* (advance_to reports it) */
            return 2;
        }
        if (T > run->t) { /* (advance_to: a time not after the current one takes no step) */
            while (run->t < T) {
                /* (the state before the step: what the reference restarts from on a failure) */
                double t0 = run->t, searched0 = run->searched;
                long samples0 = run->n_samples;
                int rc = x_step(X, T - run->t);
                if (rc == 2) {
                    run->t = t0, run->searched = searched0, run->n_samples = samples0;
                    run->why = 2;
                    return 2;
                }
                if (rc == 1) {
                    run->why = 1;
                    return 1;
                }
                run->n_steps++;
            }
            run->t = T;
        }
        /* the snapshot: point() */
        double *row = run->rows + (long)run->i * (7 + 2 * mx), d, wk;
        x_at(X, run->t - run->tau, row + 7, row + 7 + mx, &d, &wk);
        row[0] = run->t;
        row[1] = run->contact;
        row[2] = run->dissipated + d;
        row[3] = run->impact_loss;
        row[4] = run->external_work + wk;
        row[5] = run->n_contacts;
        row[6] = run->last_contact;
    }
    return 0;
}
