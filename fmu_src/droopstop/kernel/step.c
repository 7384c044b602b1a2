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
 * Returns 1 and writes z1, f, out, books when the step is event-free and finite; returns 0 and
 * writes nothing the caller keeps when it is not (the caller then takes the reference path from
 * the unchanged state).  Plain C99, no Python headers: loaded with ctypes (droopstop.kernel).
 * The arithmetic is the reference's, in another order: results agree to round-off, amplified by
 * the impacts as any other change of order is (tests/test_kernel.py measures it).
 */
#include <math.h>
#include <string.h>

#define DS_KERNEL_VERSION 5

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
    const double *T;    /* N x n */
    const double *o;    /* N */
    /* held load: rest of the centrifugal stiffness */
    const double *KGT;  /* N x n: K_G T */
    const double *KGo;  /* N: K_G o */
    /* aerodynamics */
    const double *ST;   /* ns x n: S T (displacement rows at the stations, in x) */
    const double *S1T;  /* ns x n */
    const double *S1o;  /* ns */
    const double *STdr; /* N x ns */
    const double *radii, *twist_shape; /* ns */
    double q_factor, twist, lift_slope, cd0, drag_rise, sin_stall, sin_hi, plate_normal;
    /* one Newmark step of size h: z1 = A z0 + c + B g */
    const double *A;    /* 3n x 3n */
    const double *c;    /* 3n */
    const double *B;    /* 3n x n */
    const double *Lt;   /* n_lt x n: sqrt(h) L^T, C = L L^T (the damping roots) */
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
    const double *L;    /* (nl + 2n) x 2n */
    const double *off;  /* nl */
    double oKo, stop_angle, K_beta;
    const double *reaction_load; /* N or NULL */
} ds_plan;

int ds_kernel_version(void) { return DS_KERNEL_VERSION; }

/* four partial sums: the additions of one sum do not wait on each other (a single accumulator
 * is bound by the latency of the add, about 3x slower here) */
static double dot(const double *a, const double *b, int n)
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

static int hermite_dip(double g0, double g1, double d0, double d1, int falling)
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
                double p = (2 * pow(s, 3) - 3 * pow(s, 2) + 1) * g0 + (pow(s, 3) - 2 * pow(s, 2) + s) * d0 +
                           (-2 * pow(s, 3) + 3 * pow(s, 2)) * g1 + (pow(s, 3) - pow(s, 2)) * d1;
                if ((falling && p <= 0) || (!falling && p > 0)) return 1;
            }
        }
    }
    return 0;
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

/* the held load f (N) and its generalised g (n) at the state x, v (droopstop.rotor.RotorRun.configure) */
static void held_load(const ds_plan *p, const double *x, const double *v, const double *in, const double *vz,
                      double *f, double *g, double *work_ns)
{
    const int n = p->n, N = p->N, ns = p->ns;
    const double omega = in[0], rest = in[1], cps = in[2], sps = in[3], vx = in[4], vy = in[5], theta0 = in[6];
    for (int k = 0; k < N; k++) f[k] = 0.0;
    if (rest != 0.0)
        for (int k = 0; k < N; k++) f[k] = -rest * (p->KGo[k] + dot(p->KGT + (long)k * n, x, n));
    if (p->has_aero) {
        const double ur = vx * cps + vy * sps, uc = vx * sps - vy * cps;
        double st = sin(theta0), ct = cos(theta0);
        double *Fz = work_ns;
        double *sa = work_ns + ns, *ca = work_ns + 2 * ns, *cphi = work_ns + 3 * ns, *sphi = work_ns + 4 * ns;
        double *u2s = work_ns + 5 * ns;
        double smax = 0.0;
        for (int i = 0; i < ns; i++) {
            double ut = omega * p->radii[i] + uc;
            double up = vz[i] - dot(p->ST + (long)i * n, v, n);
            if (ur != 0.0) up -= ur * (p->S1o[i] + dot(p->S1T + (long)i * n, x, n));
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
        for (int k = 0; k < N; k++) f[k] += dot(p->STdr + (long)k * ns, Fz, ns);
    }
    for (int j = 0; j < n; j++) {
        double s = 0.0;
        for (int k = 0; k < N; k++) s += p->T[(long)k * n + j] * f[k];
        g[j] = s;
    }
}

/* One event-free communication step of m internal steps (see the file's comment).
 *   z0 (3n) the state, in (7): Omega, Omega^2 - Omega_q^2, cos psi, sin psi, V_x, V_y, theta_0 at psi;
 *   vz (ns) the airwake; work: at least 11 n + N + 6 ns + 3 n_ev (+ r with a stacked operator) doubles.
 *   Writes z1 (3n), f (N, the held load when has_load), out (7 + ng): hinge angle, tip deflection,
 *   tip velocity, hinge rate, stop moment, mechanical energy, root moment, strains; books (2): the
 *   dissipation and the external work of the step. */
int ds_step(const ds_plan *p, const double *z0, const double *in, const double *vz, double *z1, double *f,
            double *out, double *books, double *work, int m)
{
    const int n = p->n, N = p->N, s = 3 * n, n_ev = p->n_ev;
    double *za = work, *zb = za + s, *g = zb + s, *rhs = g + n, *bg = rhs + n, *fl = bg + s, *wns = fl + N;
    double *gp = wns + 6 * p->ns, *dp = gp + n_ev, *lo = dp + n_ev, *y = lo + n_ev;
    if (m < 1) return 0;
    memcpy(za, z0, sizeof(double) * s);
    const double *x0 = z0, *v0 = z0 + n;
    for (int i = 0; i < n; i++) g[i] = 0.0;
    if (p->has_load) {
        held_load(p, x0, v0, in, vz, fl, g, wns);
        for (int k = 0; k < N; k++)
            if (!isfinite(fl[k])) return 0;
        /* the acceleration of the new load: M^-1 (f_c - C v - K x + g) */
        for (int i = 0; i < n; i++)
            rhs[i] = p->fc[i] - dot(p->C + (long)i * n, v0, n) - dot(p->K + (long)i * n, x0, n) + g[i];
        for (int i = 0; i < n; i++) za[2 * n + i] = p->has_minv ? dot(p->Minv + (long)i * n, rhs, n) : rhs[i];
    }
    for (int e = 0; e < n_ev; e++) lo[e] = (p->loaded[e] && p->has_load) ? dot(p->lrow + (long)e * N, fl, N) : 0.0;
    double diss = 0.0;
    double *zn;
    if (p->W) {
        if (m != p->m) return 0;
        const int re = 2 * (m + 1) * n_ev;
        for (int i = 0; i < p->r; i++) {
            double t = dot(p->W + (long)i * s, za, s) + p->w[i];
            if (p->has_load) t += dot(p->H + (long)i * n, g, n);
            y[i] = t;
        }
        for (int i = 0; i < re; i++)
            if (!isfinite(y[i])) return 0;
        for (int e = 0; e < n_ev; e++) {
            const double *G = y + 2 * (m + 1) * e, *D = G + (m + 1);
            double ga = G[0] + lo[e], da = D[0];
            for (int k = 1; k <= m; k++) {
                double ge = G[k] + lo[e], de = D[k];
                if (may_hit(ga, da, ge, de, p->h, p->falling[e], p->inside[e])) return 0;
                ga = ge;
                da = de;
            }
        }
        for (int i = 0; i < p->n_u; i++) diss += y[re + i] * y[re + i];
        zn = y + re + p->n_u;
        for (int i = 0; i < s; i++)
            if (!isfinite(zn[i])) return 0;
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
            for (int i = 0; i < n; i++) zn[2 * n + i] = dot(p->A + (long)(2 * n + i) * s, zc, s) + bg[2 * n + i];
            for (int i = 0; i < n; i++) {
                double as = zc[2 * n + i] + zn[2 * n + i];
                zn[n + i] = zc[n + i] + h2 * as;
                zn[i] = zc[i] + h * zc[n + i] + h4 * as;
            }
            for (int i = 0; i < s; i++)
                if (!isfinite(zn[i])) return 0;
            for (int e = 0; e < n_ev; e++) {
                double ge = dot(p->E + (long)e * n, zn, n) + p->eoff[e] + lo[e];
                double de = dot(p->E + (long)e * n, zn + n, n);
                if (may_hit(gp[e], dp[e], ge, de, p->h, p->falling[e], p->inside[e])) return 0;
                gp[e] = ge;
                dp[e] = de;
            }
            for (int q = 0; q < p->n_lt; q++) {
                const double *Lq = p->Lt + (long)q * n;
                double u = 0.0;
                for (int i = 0; i < n; i++) u += Lq[i] * (0.5 * (zc[n + i] + zn[n + i]));
                diss += u * u;
            }
            double *t = zc;
            zc = zn;
            zn = t;
        }
        zn = zc; /* the last state */
    }
    if (!isfinite(diss)) return 0;
    double work_ext = 0.0;
    if (p->has_load)
        for (int i = 0; i < n; i++) work_ext += g[i] * (zn[i] - x0[i]);
    /* outputs of z1 = [x1, v1, a1] */
    const int nl = p->nl, ng = p->ng;
    double cols[64], q[2] = {0.0, 0.0};
    if (nl > 64) return 0;
    for (int i = 0; i < nl; i++) cols[i] = dot(p->L + (long)i * 2 * n, zn, 2 * n) + p->off[i];
    for (int c = 0; c < 2; c++)
        for (int i = 0; i < n; i++) q[c] += zn[c * n + i] * dot(p->L + (long)(nl + c * n + i) * 2 * n, zn, 2 * n);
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
    double kinetic = 0.5 * q[1], elastic = 0.5 * q[0] + cols[3 + ng] + 0.5 * p->oKo, gravity = -cols[4 + ng];
    out[0] = beta;
    out[1] = cols[1];
    out[2] = cols[6 + ng];
    out[3] = cols[5 + ng];
    out[4] = moment;
    out[5] = kinetic + elastic + st + gravity;
    out[6] = cols[2 + ng];
    for (int k = 0; k < ng; k++) out[7 + k] = cols[2 + k];
    memcpy(z1, zn, sizeof(double) * s);
    if (p->has_load) memcpy(f, fl, sizeof(double) * N);
    books[0] = diss;
    books[1] = work_ext;
    return 1;
}
