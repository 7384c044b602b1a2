/* Evaluation kernel (issue 15): the event-free block of droopstop.solvers.newmark._fast_block in C.
 *
 *   y = W z + w (+ H g),  then per event the scan of droopstop.events.first_hit over its gap and
 *   rate rows (with the cubic Hermite dip test), the dissipation u . u and the last state z1.
 *
 * Returns 1 when the block is event-free (z1, *diss written), 0 when an event may be inside or a
 * value is not finite (nothing committed: the caller takes the general path).  No Python headers;
 * loaded with ctypes by benchmarks/eval_kernels.py.
 */
#include <math.h>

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
                double s2 = s * s, s3 = s2 * s;
                double p = (2 * s3 - 3 * s2 + 1) * g0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * g1 + (s3 - s2) * d1;
                if ((falling && p <= 0) || (!falling && p > 0)) return 1;
            }
        }
    }
    return 0;
}

/* first_hit over steps 0..m-1 with G[0], D[0] the values before the first step: 1 if a hit */
static int hit(const double *G, const double *D, double lo, int m, double h, int falling, int inside)
{
    double gp = G[0] + lo, dp = D[0];
    for (int i = 1; i <= m; i++) {
        double g = G[i] + lo, d = D[i];
        int ht, dip;
        if (falling) {
            ht = (gp > 0 && 0 >= g) || (inside && gp <= 0 && ((g <= 0 && d <= 0) || dp <= 0));
            dip = !ht && gp > 0 && g > 0 && dp < 0 && 0 < d;
        } else {
            ht = gp <= 0 && 0 < g;
            dip = !ht && gp <= 0 && g <= 0 && dp > 0 && 0 > d;
        }
        if (dip) ht = hermite_dip(gp, g, dp * h, d * h, falling);
        if (ht) return 1;
        gp = g;
        dp = d;
    }
    return 0;
}

int ds_fast_block(int rows, int cols, const double *W, const double *w, const double *z,
                  int nh, const double *H, const double *g,
                  int n_ev, const int *falling, const int *inside, const double *load_off,
                  int m, double h, int n_u, int n_state, double *y, double *z1, double *diss)
{
    for (int i = 0; i < rows; i++) {
        const double *Wi = W + (long)i * cols;
        double s = 0.0;
        for (int j = 0; j < cols; j++) s += Wi[j] * z[j];
        s += w[i];
        if (nh) {
            const double *Hi = H + (long)i * nh;
            double t = 0.0;
            for (int j = 0; j < nh; j++) t += Hi[j] * g[j];
            s += t;
        }
        y[i] = s;
    }
    int r = 2 * (m + 1) * n_ev;
    double check = 0.0;
    for (int i = 0; i < r; i++) check += y[i];
    if (!isfinite(check)) return 0;
    for (int e = 0; e < n_ev; e++) {
        const double *G = y + 2 * (m + 1) * e, *D = G + (m + 1);
        if (hit(G, D, load_off[e], m, h, falling[e], inside[e])) return 0;
    }
    double u2 = 0.0;
    for (int i = 0; i < n_u; i++) u2 += y[r + i] * y[r + i];
    double zs = 0.0;
    for (int i = 0; i < n_state; i++) { z1[i] = y[r + n_u + i]; zs += z1[i]; }
    if (!isfinite(u2) || !isfinite(zs)) return 0;
    *diss = u2;
    return 1;
}
