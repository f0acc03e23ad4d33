/* The law of the example controller FMU, shared by its FMI 2.0 and FMI 3.0 entry points.

   Compiled with -DENTRIES=<entries of x13 and x46> -DN=<reference dimension> -DM=<outputs> and
   one law: -DLAW_PD (u = kp (p - x13) + kd (v - x46) + ff a, on the first N entries),
   -DLAW_PASSTHROUGH (u[j] = x13[j]: the outputs of the same instant), -DLAW_DELAY (u[j] = x13[j]
   of the instant before, a state set in doStep) or -DLAW_CRASH (the PD, which aborts its process
   at t = 0.05 s). The value references are those build.py writes
   into the model description: x13[i] = 1 + i, x46[i] = 101 + i, p[i] = 201 + i, v[i] = 301 + i,
   a[i] = 401 + i, u[j] = 501 + j, kp = 1001, kd = 1002, ff = 1003 (Boolean). */
#ifndef FLATLOOPS_EXAMPLE_LAW_H
#define FLATLOOPS_EXAMPLE_LAW_H

#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define VR_X13 1
#define VR_X46 101
#define VR_P 201
#define VR_V 301
#define VR_A 401
#define VR_U 501
#define VR_KP 1001
#define VR_KD 1002
#define VR_FF 1003

typedef struct {
    double x13[ENTRIES], x46[ENTRIES], p[N], v[N], a[N];
    double held[M];       /* LAW_DELAY: x13 of the instant before */
    double kp, kd;        /* [N m/rad], [N m s/rad] (or N/m, N s/m) */
    int ff;               /* add the reference's acceleration */
    double time;          /* the FMU's time: each doStep must start where the last ended */
} Law;

static void law_defaults(Law *s) {
    memset(s, 0, sizeof *s);
    s->kp = 10.0;
    s->kd = 2.0;
    s->ff = 1;
}

/* The address of the Real (Float64) variable of value reference vr, or NULL. */
static double *law_real(Law *s, unsigned vr) {
    if (vr >= VR_X13 && vr < VR_X13 + ENTRIES) return &s->x13[vr - VR_X13];
    if (vr >= VR_X46 && vr < VR_X46 + ENTRIES) return &s->x46[vr - VR_X46];
    if (vr >= VR_P && vr < VR_P + N) return &s->p[vr - VR_P];
    if (vr >= VR_V && vr < VR_V + N) return &s->v[vr - VR_V];
    if (vr >= VR_A && vr < VR_A + N) return &s->a[vr - VR_A];
    if (vr == VR_KP) return &s->kp;
    if (vr == VR_KD) return &s->kd;
    return NULL;
}

/* The output u[j] (j from 0) at the current inputs. */
static double law_output(const Law *s, size_t j) {
#if defined(LAW_PD)
    double u = s->kp * (s->p[j] - s->x13[j]) + s->kd * (s->v[j] - s->x46[j]);
    return s->ff ? u + s->a[j] : u;
#elif defined(LAW_PASSTHROUGH)
    return s->x13[j];
#elif defined(LAW_DELAY)
    return s->held[j];
#elif defined(LAW_CRASH)
    return s->kp * (s->p[j] - s->x13[j]) + s->kd * (s->v[j] - s->x46[j]);
#else
#error "give one law: -DLAW_PD, -DLAW_PASSTHROUGH, -DLAW_DELAY or -DLAW_CRASH"
#endif
}

/* doStep(t, h): advance the law's states over [t, t + h]; 0 when t is where the last step ended
   (to a part in 1e9: the host computes t_k = k h, the FMU adds h up). */
static int law_step(Law *s, double t, double h) {
    double scale = s->time > 1.0 ? s->time : 1.0;
    if (t - s->time > 1e-9 * scale || s->time - t > 1e-9 * scale || !(h > 0)) return -1;
#if defined(LAW_DELAY)
    for (size_t j = 0; j < M; j++) s->held[j] = s->x13[j];
#elif defined(LAW_CRASH)
    if (t >= 0.05) abort();  /* a controller that takes its process down (SIGABRT) */
#endif
    s->time = t + h;
    return 0;
}

#endif
