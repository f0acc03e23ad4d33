/* A controller in its own process, over flatloops' ZeroMQ protocol (version 1): the reference
   client in C, the same law as client.py (u = kp (p - x13) + kd (v - x46) + ff a on the first n
   entries; parameters kp, kd, ff; one state per session).

   Build (build.py does this, against the libzmq pyzmq ships or the system's):
       cc -O2 -std=c99 client.c -o client -lzmq
   Run by flatloops:    python -m bench arm --traj 3 --controller 'process:./client'
   or on its own:       ./client tcp://127.0.0.1:5555 &  then  --controller zmq:tcp://127.0.0.1:5555
   --exit-at T: exit at the first step at or after T [s] (what flatloops must survive). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef HAVE_ZMQ_H
#include <zmq.h>
#else
/* The few functions of libzmq's stable C API this client calls (zmq.h is not always installed;
   pyzmq's wheels carry the library without its header). */
#define ZMQ_REP 4
void *zmq_ctx_new(void);
void *zmq_socket(void *context, int type);
int zmq_bind(void *socket, const char *endpoint);
int zmq_recv(void *socket, void *buffer, size_t length, int flags);
int zmq_send(void *socket, const void *buffer, size_t length, int flags);
int zmq_close(void *socket);
int zmq_ctx_term(void *context);
#endif

#define MAX_MESSAGE 65536
#define MAX_SESSIONS 1024
#define MAX_N 64

typedef struct {
    uint32_t n, entries, inputs, derivatives;
    double kp, kd, ff;
    int used;
} Session;

static Session sessions[MAX_SESSIONS];
static unsigned char in[MAX_MESSAGE], out[MAX_MESSAGE];

static uint32_t u32(const unsigned char *p) { uint32_t v; memcpy(&v, p, 4); return v; }  /* x86-64, arm64: LE */

static size_t head(const char *tag, uint32_t session) {
    memcpy(out, tag, 4);
    memcpy(out + 4, &session, 4);
    return 8;
}

static size_t error(uint32_t session, const char *message) {
    size_t k = head("FLE1", session), length = strlen(message);
    memcpy(out + k, message, length);
    return k + length;
}

/* The number after "name": in a flat JSON object of numbers, or the default. */
static double json_number(const char *json, const char *name, double fallback) {
    char key[64];
    snprintf(key, sizeof key, "\"%s\":", name);
    const char *at = strstr(json, key);
    return at ? strtod(at + strlen(key), NULL) : fallback;
}

static size_t handle(size_t size, double exit_at) {
    if (size < 8) return error(0, "a message without its header");
    uint32_t session = u32(in + 4);
    if (!memcmp(in, "FLD1", 4)) {
        const char *info = "{\"name\": \"c-pd\", \"description\": \"a PD over ZeroMQ (the C reference client)\", "
                           "\"parameters\": {\"kp\": 10.0, \"kd\": 2.0, \"ff\": 1.0}, \"systems\": null}";
        size_t k = head("FLI1", 0);
        memcpy(out + k, info, strlen(info));
        return k + strlen(info);
    }
    if (session >= MAX_SESSIONS) return error(session, "session number too large for this client");
    Session *s = &sessions[session];
    if (!memcmp(in, "FLS1", 4)) {
        uint32_t version = u32(in + 8), n = u32(in + 12), entries = u32(in + 16), inputs = u32(in + 20);
        uint32_t derivatives = u32(in + 24);
        /* period at in + 28 (unused by a PD), then the system's name, then the parameters' JSON */
        uint32_t name_length = u32(in + 36);
        uint32_t params_length = u32(in + 40 + name_length);
        char params[4096];
        if (params_length >= sizeof params) return error(session, "parameters too long");
        memcpy(params, in + 44 + name_length, params_length);
        params[params_length] = 0;
        if (version != 1) return error(session, "this client speaks protocol version 1");
        if (inputs != n || n > MAX_N || entries > MAX_N || derivatives > 4)
            return error(session, "not a system for a PD");
        s->n = n; s->entries = entries; s->inputs = inputs; s->derivatives = derivatives; s->used = 1;
        s->kp = json_number(params, "kp", 10.0);
        s->kd = json_number(params, "kd", 2.0);
        s->ff = json_number(params, "ff", 1.0);
        return head("FLR1", session);
    }
    if (!memcmp(in, "FLT1", 4)) {
        if (!s->used) return error(session, "a step before its start");
        uint32_t n = s->n, e = s->entries;
        if (size != 8 + 8 * (1 + 2 * e + (1 + s->derivatives) * n)) return error(session, "a step of the wrong size");
        double v[1 + 2 * MAX_N + 5 * MAX_N];
        memcpy(v, in + 8, size - 8);
        const double t = v[0], *x13 = v + 1, *x46 = v + 1 + e, *p = v + 1 + 2 * e, *pv = p + n, *pa = p + 2 * n;
        if (exit_at >= 0 && t >= exit_at) exit(7);
        size_t k = head("FLU1", session);
        for (uint32_t i = 0; i < n; i++) {
            double u = s->kp * (p[i] - x13[i]) + s->kd * (pv[i] - x46[i]);
            if (s->ff != 0) u = u + pa[i];
            memcpy(out + k + 8 * i, &u, 8);
        }
        return k + 8 * n;
    }
    if (!memcmp(in, "FLQ1", 4)) {
        if (session == 0) {
            size_t k = head("FLR1", 0);
            return k | ((size_t)1 << 62);  /* answer, then leave */
        }
        s->used = 0;
        return head("FLR1", session);
    }
    return error(session, "unknown message");
}

int main(int argc, char **argv) {
    const char *endpoint = getenv("FLATLOOPS_ENDPOINT");
    double exit_at = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--exit-at") && i + 1 < argc) exit_at = atof(argv[++i]);
        else endpoint = argv[i];
    }
    if (!endpoint) {
        fprintf(stderr, "client: give an endpoint or set FLATLOOPS_ENDPOINT\n");
        return 2;
    }
    void *context = zmq_ctx_new(), *socket = zmq_socket(context, ZMQ_REP);
    if (zmq_bind(socket, endpoint) != 0) {
        fprintf(stderr, "client: cannot bind %s\n", endpoint);
        return 2;
    }
    for (;;) {
        int size = zmq_recv(socket, in, sizeof in, 0);
        if (size < 0) break;
        size_t k = handle((size_t)size > sizeof in ? sizeof in : (size_t)size, exit_at);
        int leave = (k >> 62) & 1;
        zmq_send(socket, out, k & (((size_t)1 << 62) - 1), 0);
        if (leave) break;
    }
    zmq_close(socket);
    zmq_ctx_term(context);
    return 0;
}
