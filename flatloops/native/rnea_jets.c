/* The jets of RNEA (value and first two time derivatives of the inverse dynamics along a motion)
 * for a serial chain of revolute joints: the same recursion as flatloops/models/rnea_jets.py,
 * which is the reference implementation (the tests hold this one to it to round-off).
 *
 * A jet is x[k][i]: k = 0, 1, 2 the order of the time derivative, i the component. A product of
 * jets follows the Leibniz rule (ab)'' = a''b + 2a'b' + ab''.
 *
 * Model layout, per joint (JOINT_SIZE doubles): axis (3), placement rotation (3 x 3, row major),
 * placement translation (3), mass, centre of mass (3), rotational inertia about the centre of
 * mass (3 x 3, row major). Then gravity (3). Pinocchio's conventions: motions [v; omega], forces
 * [f; n], the base accelerating at -gravity. */

#include <math.h>

#define JOINT_SIZE 28
#define MAX_JOINTS 32

typedef double jet3[3][3];     /* [order][component] */
typedef double jet33[3][3][3]; /* [order][row][column] */

static const double BINOM[3][3] = {{1, 0, 0}, {1, 1, 0}, {1, 2, 1}};

static void cross(const double a[3], const double b[3], double out[3]) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* out = a x b, jets */
static void jet_cross(const jet3 a, const jet3 b, jet3 out) {
    double c[3];
    for (int k = 0; k < 3; ++k) {
        out[k][0] = out[k][1] = out[k][2] = 0.0;
        for (int j = 0; j <= k; ++j) {
            cross(a[j], b[k - j], c);
            for (int i = 0; i < 3; ++i) out[k][i] += BINOM[k][j] * c[i];
        }
    }
}

/* out = R x (transpose: R^T x), R a matrix jet */
static void jet_matvec(const jet33 r, const jet3 x, int transpose, jet3 out) {
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 3; ++i) {
            double s = 0.0;
            for (int j = 0; j <= k; ++j) {
                double t = 0.0;
                for (int l = 0; l < 3; ++l)
                    t += (transpose ? r[j][l][i] : r[j][i][l]) * x[k - j][l];
                s += BINOM[k][j] * t;
            }
            out[k][i] = s;
        }
}

/* out = A x, A a constant matrix */
static void const_matvec(const double a[3][3], const jet3 x, jet3 out) {
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 3; ++i) out[k][i] = a[i][0] * x[k][0] + a[i][1] * x[k][1] + a[i][2] * x[k][2];
}

/* out = p x x, p a constant vector */
static void const_cross(const double p[3], const jet3 x, jet3 out) {
    for (int k = 0; k < 3; ++k) cross(p, x[k], out[k]);
}

static void matmul(const double a[3][3], const double b[3][3], double out[3][3]) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) out[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
}

/* (f_lin, f_ang) = I (lin, ang) for the spatial inertia about the body origin,
 * I = [m, -m[c]; m[c], Ic - m[c][c]], c the centre of mass, Ic the inertia about it. */
static void spatial_inertia(double mass, const double com[3], const double inertia[3][3], const jet3 lin,
                            const jet3 ang, jet3 f_lin, jet3 f_ang) {
    jet3 cw, cv, iw, ccw;
    const_cross(com, ang, cw);   /* c x omega */
    const_cross(com, lin, cv);   /* c x v */
    const_matvec(inertia, ang, iw);
    const_cross(com, cw, ccw);   /* c x (c x omega) */
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 3; ++i) {
            f_lin[k][i] = mass * lin[k][i] - mass * cw[k][i];
            f_ang[k][i] = mass * cv[k][i] + iw[k][i] - mass * ccw[k][i];
        }
}

/* The joint's parent -> child rotation jet R = R_placement Rot(axis, q), q a scalar jet. */
static void rotation_jet(const double axis[3], const double placement[3][3], const double q[3], jet33 r) {
    double k[3][3] = {{0, -axis[2], axis[1]}, {axis[2], 0, -axis[0]}, {-axis[1], axis[0], 0}};
    double kk[3][3], rot[3][3], rk[3][3], rkk[3][3];
    matmul(k, k, kk);
    double s = sin(q[0]), c = 1.0 - cos(q[0]);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) rot[i][j] = (i == j) + s * k[i][j] + c * kk[i][j];
    matmul(placement, rot, r[0]);
    matmul(r[0], k, rk);
    matmul(r[0], kk, rkk);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            r[1][i][j] = rk[i][j] * q[1];
            r[2][i][j] = rkk[i][j] * q[1] * q[1] + rk[i][j] * q[2];
        }
}

/* Jets of tau (3 x n, [order][joint]) from the jets of q, q' and w (each 3 x n, [order][joint]).
 * Returns 0, or -1 if n is outside 1..MAX_JOINTS. */
int rnea_jets(int n, const double *model, const double *q, const double *v, const double *w, double *tau) {
    if (n < 1 || n > MAX_JOINTS) return -1;
    const double *gravity = model + n * JOINT_SIZE;
    jet3 lin = {{0}}, ang = {{0}}, alin = {{0}}, aang = {{0}};
    for (int i = 0; i < 3; ++i) alin[0][i] = -gravity[i];
    jet33 rot[MAX_JOINTS];
    jet3 force[MAX_JOINTS], torque[MAX_JOINTS];
    for (int b = 0; b < n; ++b) {
        const double *p = model + b * JOINT_SIZE;
        const double *axis = p, *trans = p + 12, *com = p + 16;
        double placement[3][3], inertia[3][3];
        for (int i = 0; i < 9; ++i) placement[i / 3][i % 3] = p[3 + i];
        for (int i = 0; i < 9; ++i) inertia[i / 3][i % 3] = p[19 + i];
        double mass = p[15];
        double qb[3] = {q[b], q[n + b], q[2 * n + b]};
        rotation_jet(axis, placement, qb, rot[b]);
        jet3 spin, accel, t1, t2;
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) {
                spin[k][i] = v[k * n + b] * axis[i];
                accel[k][i] = w[k * n + b] * axis[i];
            }
        /* the parent's motion seen in this body (actInv), plus the joint's */
        const_cross(trans, ang, t1);
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) t1[k][i] = lin[k][i] - t1[k][i];
        jet_matvec(rot[b], t1, 1, lin);
        jet_matvec(rot[b], ang, 1, t2);
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) ang[k][i] = t2[k][i] + spin[k][i];
        const_cross(trans, aang, t1);
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) t1[k][i] = alin[k][i] - t1[k][i];
        jet_matvec(rot[b], t1, 1, alin);
        jet_matvec(rot[b], aang, 1, t2);
        /* a = X a_parent + S w + v x (S q') */
        jet3 c_ang, c_lin;
        jet_cross(ang, spin, c_ang);
        jet_cross(lin, spin, c_lin);
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) {
                aang[k][i] = t2[k][i] + accel[k][i] + c_ang[k][i];
                alin[k][i] = alin[k][i] + c_lin[k][i];
            }
        /* f = I a + v x* (I v) */
        jet3 h_lin, h_ang, ia_lin, ia_ang, x1, x2, x3;
        spatial_inertia(mass, com, inertia, lin, ang, h_lin, h_ang);   /* momentum I v */
        spatial_inertia(mass, com, inertia, alin, aang, ia_lin, ia_ang);
        jet_cross(ang, h_lin, x1);
        jet_cross(ang, h_ang, x2);
        jet_cross(lin, h_lin, x3);
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) {
                force[b][k][i] = ia_lin[k][i] + x1[k][i];
                torque[b][k][i] = ia_ang[k][i] + x2[k][i] + x3[k][i];
            }
    }
    for (int b = n - 1; b >= 0; --b) {
        const double *axis = model + b * JOINT_SIZE;
        for (int k = 0; k < 3; ++k)
            tau[k * n + b] = torque[b][k][0] * axis[0] + torque[b][k][1] * axis[1] + torque[b][k][2] * axis[2];
        if (b > 0) { /* the parent carries this body's force: R f, R n + p x R f */
            const double *trans = model + b * JOINT_SIZE + 12;
            jet3 rf, rn, pf;
            jet_matvec(rot[b], force[b], 0, rf);
            jet_matvec(rot[b], torque[b], 0, rn);
            const_cross(trans, rf, pf);
            for (int k = 0; k < 3; ++k)
                for (int i = 0; i < 3; ++i) {
                    force[b - 1][k][i] += rf[k][i];
                    torque[b - 1][k][i] += rn[k][i] + pf[k][i];
                }
        }
    }
    return 0;
}
