/* droopstop_guard.c - the FMI 2.0 entry points of the DroopStopBlade FMU: a thin guard in front of
 * pythonfmu 0.7's wrapper.
 *
 * Built by build_fmu.py as binaries/linux64/DroopStopBlade.so.  pythonfmu's own library ships next to
 * it as DroopStopBlade_pythonfmu.so and is loaded with dlopen(RTLD_NOW | RTLD_LOCAL).  Every fmi2*
 * function (and finalizePythonInterpreter) is exported here and forwarded after the checks below.
 * guard_model.h is generated from modelDescription.xml by build_fmu.py (GUID, value-reference table).
 *
 * Why each rule exists (root causes measured on pythonfmu 0.7.0, see fmu_src/README.md):
 *  1. Dead after fmi2Fatal.  pythonfmu turns every Python exception into fmi2Fatal and, on the way,
 *     drops its references to the slave class, instance and log list without clearing the pointers;
 *     the next call (the second fatal at the latest) uses freed memory and segfaults, and so do
 *     fmi2FreeInstance and fmi2Reset of such an instance.  So an instance that returned fmi2Fatal (or
 *     fmi2Error, which pythonfmu returns only for a C++ exception that may leave the GIL held) is
 *     never called again: every later call returns fmi2Fatal, and fmi2FreeInstance frees only the
 *     guard's record (the pythonfmu instance is leaked on purpose, which is clean).
 *  2. Value references, types and causality are checked against the model description, so that a
 *     wrong reference, a getReal on an Integer or a set on an output is an fmi2Error, never a Python
 *     exception.
 *  3. fmi2SetString values must be valid UTF-8 (CPython's strict rules): pythonfmu stores the NULL of a
 *     failed decode and reports a missing set_string instead, with a fatal.
 *  4. fmi2Instantiate: the GUID and the co-simulation type are checked (pythonfmu reads neither), the
 *     resource URI is decoded here (pythonfmu decodes only %20 and segfaults on a folder without its
 *     files) and pythonfmu gets a plain absolute path to a folder known to hold its files.
 *  5. The FMI 2.0 co-simulation state machine is enforced (pythonfmu enforces none of it): a call in
 *     the wrong state is refused with fmi2Error and changes nothing.
 *  6. The status of a call is the worst status the model logged during it: the Python slave can only
 *     log an error (pythonfmu ignores its return values outside do_step), so a refused parameter set
 *     at fmi2ExitInitializationMode or a rejected FMU state comes back as fmi2Error.
 *  7. Serialised states: the envelope (header and SHA-256 of the body, the format of
 *     droopstop.statecodec) is checked before pythonfmu sees the bytes.
 *  8. Logging: pythonfmu is always instantiated with logging on (it drops even fatal messages
 *     otherwise); the guard applies the host's switch and categories (warnings and worse always pass),
 *     never passes a NULL category, and never hands the host a message as a printf format.
 *  9. NULL or unknown component pointers and NULL arrays are refused.
 * 10. Not a defect, a cost: each call into Python costs a few microseconds.  Gets of outputs only
 *     are answered from the copy the model hands over at the end of its step (see "outputs
 *     answered here").
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"

struct guard_var {
    unsigned vr;
    int type, causality, variability;
    const char *name;
};
enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };
enum { C_PARAMETER, C_CALCULATED, C_INPUT, C_OUTPUT, C_LOCAL, C_INDEPENDENT };
enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS };
#include "guard_model.h"
#define N_VARS (sizeof GUARD_VARS / sizeof GUARD_VARS[0])
#define STATE_MAGIC "DROOPSTOP-STATE 1\n"

/* ------------------------------------------------------------------ pythonfmu's library */
#define FMI_FUNCS(X)                                                                                       \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode)           \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger)           \
    X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize)               \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2DoStep) X(fmi2GetStatus) X(fmi2GetRealStatus)      \
    X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)
static struct {
#define DECLARE(f) f##TYPE *f;
    FMI_FUNCS(DECLARE)
#undef DECLARE
    void (*finalize)(void);
} P;
static void *pythonfmu_lib;
static int finalized;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

static int load_pythonfmu(char *err, size_t n) {
    if (pythonfmu_lib) return 1;
    Dl_info info;
    if (!dladdr((void *)&load_pythonfmu, &info) || !info.dli_fname) {
        snprintf(err, n, "cannot locate the FMU binary (dladdr failed)");
        return 0;
    }
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    size_t dir = slash ? (size_t)(slash - path) + 1 : 0;
    snprintf(path + dir, sizeof path - dir, "%s", GUARD_INNER_LIBRARY);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        snprintf(err, n, "cannot load %s: %s", path, dlerror());
        return 0;
    }
#define LOAD(f)                                                 \
    if (!(P.f = (f##TYPE *)dlsym(h, #f))) {                     \
        snprintf(err, n, "%s does not export %s", path, #f);    \
        dlclose(h);                                             \
        return 0;                                               \
    }
    FMI_FUNCS(LOAD)
#undef LOAD
    P.finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    pythonfmu_lib = h;
    return 1;
}

/* ------------------------------------------------------------------ instances */
enum { S_INSTANTIATED = 1, S_INIT = 2, S_STEP = 4, S_TERMINATED = 8, S_ERROR = 16, S_DEAD = 32 };
#define S_LIVE (S_INSTANTIATED | S_INIT | S_STEP | S_TERMINATED | S_ERROR)

typedef struct Guard {
    struct Guard *next; /* registry of live records: unknown pointers are refused, never dereferenced */
    fmi2Component inner;
    int state;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions to_inner; /* pythonfmu keeps a pointer to it: lives as long as the instance */
    char *name;
    int logging;
    size_t n_categories;
    char **categories;
    int stop_defined;
    double stop_time;
    fmi2Status worst; /* worst status logged by the model during the current call */
    char error[768];  /* why the instance is in the error state */
    /* the outputs the model handed over during its last step (droopstop_guard_publish), in the
     * order of OUT_VR; valid until the next call that is not a get (see "outputs answered here") */
    int published, copy_valid;
    double outputs[N_VARS];
} Guard;

static Guard *registry;

static Guard *find(fmi2Component c) {
    Guard *g;
    pthread_mutex_lock(&lock);
    for (g = registry; g && (void *)g != c; g = g->next) {
    }
    pthread_mutex_unlock(&lock);
    return g;
}

static void unregister(Guard *g) {
    pthread_mutex_lock(&lock);
    for (Guard **p = &registry; *p; p = &(*p)->next)
        if (*p == g) {
            *p = g->next;
            break;
        }
    pthread_mutex_unlock(&lock);
}

static const char *state_text(int s) {
    switch (s) {
    case S_INSTANTIATED: return "before fmi2EnterInitializationMode";
    case S_INIT: return "in initialisation mode";
    case S_STEP: return "after fmi2ExitInitializationMode";
    case S_TERMINATED: return "after fmi2Terminate";
    case S_ERROR: return "in the error state";
    default: return "after fmi2Fatal";
    }
}

/* ------------------------------------------------------------------ logging */
static const char *status_category(fmi2Status s) {
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static void emit(Guard *g, fmi2Status s, const char *category, const char *msg) {
    if (!category || !*category) category = status_category(s);
    if (s == fmi2Error && g->state != S_DEAD && !g->error[0]) snprintf(g->error, sizeof g->error, "%s", msg);
    if (!g->host.logger) return;
    if (s < fmi2Warning) { /* warnings and worse always reach the host, the rest when asked for */
        if (!g->logging) return;
        if (g->n_categories) {
            size_t i;
            for (i = 0; i < g->n_categories; i++)
                if (!strcmp(g->categories[i], category) || !strcmp(g->categories[i], "logAll")) break;
            if (i == g->n_categories) return;
        }
    }
    g->host.logger(g->host.componentEnvironment, g->name, s, category, "%s", msg);
}

static void say(Guard *g, fmi2Status s, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(g, s, NULL, buf);
}

/* pythonfmu's messages arrive here (componentEnvironment = the Guard).  They are plain text: the
 * Python slave escapes % as %% for hosts that treat them as formats, which is undone here. */
static void from_model(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status s, fmi2String category,
                       fmi2String msg, ...) {
    Guard *g = (Guard *)env;
    char buf[2048];
    size_t k = 0;
    (void)instance;
    if (!g) return;
    if (s > g->worst) g->worst = s;
    for (const char *p = msg ? msg : ""; *p && k + 1 < sizeof buf; p++) {
        buf[k++] = *p;
        if (p[0] == '%' && p[1] == '%') p++;
    }
    buf[k] = 0;
    emit(g, s, category, buf);
}

static void no_logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)i, (void)s, (void)c, (void)m;
}

/* ------------------------------------------------------------------ entry and exit of a call */
#define ENTER(fn, allowed)                                                                                 \
    Guard *g = find(c);                                                                                    \
    if (!g) return fmi2Error; /* not an instance of this FMU (NULL, freed or foreign): nowhere to log */  \
    if (g->state == S_DEAD) {                                                                              \
        say(g, fmi2Fatal, "%s: refused: the instance returned fmi2Fatal earlier; only fmi2FreeInstance "   \
                          "is accepted", fn);                                                              \
        return fmi2Fatal;                                                                                  \
    }                                                                                                      \
    if (!(g->state & (allowed))) return refuse_state(g, fn);                                           \
    if (strncmp(fn, "fmi2Get", 7)) g->copy_valid = 0; /* any call but a get may change the outputs */

static fmi2Status refuse_state(Guard *g, const char *fn) {
    if (g->state == S_ERROR)
        say(g, fmi2Error, "%s is not allowed in the error state (after: %s); call fmi2Reset or fmi2FreeInstance",
            fn, g->error);
    else
        say(g, fmi2Error, "%s is not allowed %s; refused, the instance is unchanged", fn, state_text(g->state));
    return fmi2Error;
}

/* the status of a forwarded call: pythonfmu's Fatal or Error kills the instance (rule 1); otherwise
 * the worst status the model logged during the call (rule 6) */
static fmi2Status finish(Guard *g, const char *fn, fmi2Status s) {
    if (s == fmi2Fatal || s == fmi2Error) {
        g->state = S_DEAD;
        say(g, fmi2Fatal, "%s: pythonfmu returned %s; the instance is unusable from now on and will not be called "
            "again", fn, s == fmi2Fatal ? "fmi2Fatal" : "fmi2Error");
        return fmi2Fatal;
    }
    return g->worst > s ? g->worst : s;
}

#define CALL(fn, ...) (g->worst = fmi2OK, finish(g, #fn, P.fn(g->inner, __VA_ARGS__)))
#define CALL0(fn) (g->worst = fmi2OK, finish(g, #fn, P.fn(g->inner)))

/* ------------------------------------------------------------------ value references */
/* GUARD_VARS is sorted by value reference (build_fmu.guard_header): pythonfmu numbers them 0, 1, ..
 * so the reference is usually its own index; otherwise a binary search */
static const struct guard_var *variable(fmi2ValueReference vr) {
    if (vr < N_VARS && GUARD_VARS[vr].vr == vr) return &GUARD_VARS[vr];
    size_t lo = 0, hi = N_VARS;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (GUARD_VARS[mid].vr < vr)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < N_VARS && GUARD_VARS[lo].vr == vr ? &GUARD_VARS[lo] : NULL;
}

static const char *TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};

static int check_references(Guard *g, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *values,
                            int type, int set) {
    if (nvr && (!vr || !values)) {
        say(g, fmi2Error, "%s: NULL array with nvr = %zu; refused", fn, nvr);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        const struct guard_var *v = variable(vr[i]);
        if (!v) {
            say(g, fmi2Error, "%s: value reference %u is not a variable of %s; refused", fn, vr[i], GUARD_MODEL);
            return 0;
        }
        if (v->type != type) {
            say(g, fmi2Error, "%s: value reference %u is %s of type %s, not %s; refused", fn, vr[i], v->name,
                TYPE_NAME[v->type], TYPE_NAME[type]);
            return 0;
        }
        if (!set) continue;
        if (v->causality != C_PARAMETER && v->causality != C_INPUT) {
            say(g, fmi2Error, "%s: %s (value reference %u) is an %s and cannot be set; refused", fn, v->name, vr[i],
                v->causality == C_OUTPUT ? "output" : "internal variable");
            return 0;
        }
        /* fixed parameters only before the end of initialisation; tunable ones and inputs also later */
        int tunable = v->causality == C_INPUT || v->variability == V_TUNABLE;
        if (!(g->state & (S_INSTANTIATED | S_INIT)) && !(tunable && g->state == S_STEP)) {
            say(g, fmi2Error, "%s: %s (value reference %u) is a fixed parameter and cannot be set %s; refused", fn,
                v->name, vr[i], state_text(g->state));
            return 0;
        }
    }
    return 1;
}

/* CPython's strict UTF-8: no overlong forms, no surrogates, nothing above U+10FFFF */
static int valid_utf8(const unsigned char *s) {
    while (*s) {
        unsigned c = *s, lo = 0x80, hi = 0xBF;
        int n;
        if (c < 0x80) {
            s++;
            continue;
        }
        if (c >= 0xC2 && c <= 0xDF) n = 1;
        else if (c == 0xE0) n = 2, lo = 0xA0;
        else if (c == 0xED) n = 2, hi = 0x9F;
        else if (c >= 0xE1 && c <= 0xEF) n = 2;
        else if (c == 0xF0) n = 3, lo = 0x90;
        else if (c >= 0xF1 && c <= 0xF3) n = 3;
        else if (c == 0xF4) n = 3, hi = 0x8F;
        else return 0;
        if (s[1] < lo || s[1] > hi) return 0;
        for (int k = 2; k <= n; k++)
            if (s[k] < 0x80 || s[k] > 0xBF) return 0;
        s += n + 1;
    }
    return 1;
}

/* ------------------------------------------------------------------ resource location */
static int hex(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* file:///abs, file://localhost/abs or file:/abs (RFC 8089), percent-decoded; 0 and why on error */
static int uri_to_path(const char *uri, char *out, size_t n, const char **why) {
    const char *p;
    size_t k = 0;
    if (!strncmp(uri, "file://localhost/", 17)) p = uri + 16;
    else if (!strncmp(uri, "file:///", 8)) p = uri + 7;
    else if (!strncmp(uri, "file:/", 6) && uri[6] != '/') p = uri + 5;
    else {
        *why = "it is not a local file URI (file:///path, file:/path or file://localhost/path)";
        return 0;
    }
    for (; *p && *p != '?' && *p != '#'; p++) {
        int ch = (unsigned char)*p;
        if (ch == '%') {
            int a = hex(p[1]), b = a < 0 ? -1 : hex(p[2]);
            if (b < 0 || (ch = 16 * a + b) == 0) {
                *why = "its percent-encoding is invalid";
                return 0;
            }
            p += 2;
        }
        if (k + 1 >= n) {
            *why = "the path is too long";
            return 0;
        }
        out[k++] = (char)ch;
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = 0;
    return 1;
}

static int check_resources(const char *dir, const char **why) {
    struct stat st;
    char f[PATH_MAX + 300], module[256] = "";
    /* pythonfmu rewrites %20 and deletes file:// anywhere in the path it is given */
    if (strstr(dir, "%20") || strstr(dir, "file://")) return *why = "the path contains %20 or file://", 0;
    if (stat(dir, &st) || !S_ISDIR(st.st_mode)) return *why = "the folder does not exist", 0;
    snprintf(f, sizeof f, "%s/slavemodule.txt", dir);
    FILE *fp = fopen(f, "r");
    if (!fp) return *why = "the folder has no slavemodule.txt (not this FMU's resources folder)", 0;
    if (!fgets(module, sizeof module, fp)) module[0] = 0;
    fclose(fp);
    module[strcspn(module, "\r\n")] = 0;
    snprintf(f, sizeof f, "%s/%s.py", dir, module);
    if (!module[0] || stat(f, &st) || !S_ISREG(st.st_mode))
        return *why = "the slave module named in slavemodule.txt is missing", 0;
    return 1;
}

/* ------------------------------------------------------------------ SHA-256 (state envelope) */
static const uint32_t K256[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98,
    0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786,
    0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8,
    0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13,
    0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819,
    0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a,
    0x5b9cca4f, 0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
    0xc67178f2};
#define ROR(x, n) (((x) >> (n)) | ((x) << (32 - (n))))

static void sha256_block(uint32_t h[8], const unsigned char *p) {
    uint32_t w[64], a, b, c, d, e, f, g, k, t1, t2;
    for (int i = 0; i < 16; i++)
        w[i] = (uint32_t)p[4 * i] << 24 | (uint32_t)p[4 * i + 1] << 16 | (uint32_t)p[4 * i + 2] << 8 | p[4 * i + 3];
    for (int i = 16; i < 64; i++)
        w[i] = w[i - 16] + (ROR(w[i - 15], 7) ^ ROR(w[i - 15], 18) ^ (w[i - 15] >> 3)) + w[i - 7] +
               (ROR(w[i - 2], 17) ^ ROR(w[i - 2], 19) ^ (w[i - 2] >> 10));
    a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], k = h[7];
    for (int i = 0; i < 64; i++) {
        t1 = k + (ROR(e, 6) ^ ROR(e, 11) ^ ROR(e, 25)) + ((e & f) ^ (~e & g)) + K256[i] + w[i];
        t2 = (ROR(a, 2) ^ ROR(a, 13) ^ ROR(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
        k = g, g = f, f = e, e = d + t1, d = c, c = b, b = a, a = t1 + t2;
    }
    h[0] += a, h[1] += b, h[2] += c, h[3] += d, h[4] += e, h[5] += f, h[6] += g, h[7] += k;
}

static void sha256_hex(const unsigned char *data, size_t n, char out[65]) {
    uint32_t h[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
    unsigned char tail[128] = {0};
    size_t full = n / 64 * 64, rest = n - full, len = rest < 56 ? 64 : 128;
    for (size_t i = 0; i < full; i += 64) sha256_block(h, data + i);
    memcpy(tail, data + full, rest);
    tail[rest] = 0x80;
    uint64_t bits = (uint64_t)n * 8;
    for (int i = 0; i < 8; i++) tail[len - 1 - i] = (unsigned char)(bits >> (8 * i));
    for (size_t i = 0; i < len; i += 64) sha256_block(h, tail + i);
    for (int i = 0; i < 8; i++) snprintf(out + 8 * i, 9, "%08x", h[i]);
}

/* why a serialised state cannot be ours, or NULL (the envelope of droopstop.statecodec) */
static const char *bad_envelope(const unsigned char *b, size_t n) {
    size_t m = strlen(STATE_MAGIC);
    char digest[65];
    if (n < m + 65 || memcmp(b, STATE_MAGIC, m)) return "not a DroopStopBlade state (bad header or too short)";
    if (b[m + 64] != '\n') return "truncated or corrupted state (no checksum line)";
    sha256_hex(b + m + 65, n - m - 65, digest);
    if (memcmp(digest, b + m, 64)) return "corrupted or truncated state (SHA-256 checksum mismatch)";
    return NULL;
}

/* ------------------------------------------------------------------ outputs answered here
 * A master reads the outputs after every step: FMPy makes fmi2GetReal, fmi2GetInteger and
 * fmi2GetBoolean calls, each a crossing into Python through pythonfmu (a few us, as much as the
 * step's own arithmetic).  So the Python slave hands all its outputs to the guard at the end of
 * each successful step (droopstop_guard_publish, called from its do_step, in the thread of this
 * fmi2DoStep), and gets of outputs only are answered from that copy until the next call that is
 * not a get (a set, a step, a state restored, a reset ...), which invalidates it.  Everything
 * else, and every get before the first such step, goes to pythonfmu as before. */
static int OUT_SLOT[N_VARS]; /* GUARD_VARS index -> position in the copy, -1: not an output */
static unsigned OUT_VR[N_VARS];
static size_t N_OUT;
static pthread_once_t slots_once = PTHREAD_ONCE_INIT;
static __thread Guard *stepping; /* the instance whose fmi2DoStep this thread is in */

static void make_slots(void) {
    for (size_t i = 0; i < N_VARS; i++) {
        OUT_SLOT[i] = -1;
        if (GUARD_VARS[i].causality == C_OUTPUT && GUARD_VARS[i].type != T_STRING) {
            OUT_SLOT[i] = (int)N_OUT;
            OUT_VR[N_OUT++] = GUARD_VARS[i].vr;
        }
    }
}

/* the outputs the copy holds, in order: their count, and the value reference of the i-th (by
 * value reference, as GUARD_VARS is sorted) */
size_t droopstop_guard_output_count(void) {
    pthread_once(&slots_once, make_slots);
    return N_OUT;
}

long droopstop_guard_output_vr(size_t i) {
    pthread_once(&slots_once, make_slots);
    return i < N_OUT ? (long)OUT_VR[i] : -1;
}

/* the model's outputs after its step (n = droopstop_guard_output_count values, in that order;
 * Booleans 0 or 1), during a step of this thread: 1 when taken, 0 (nothing changes) otherwise */
int droopstop_guard_publish(const double *values, size_t n) {
    Guard *g = stepping;
    if (!g || !values || n != N_OUT) return 0;
    memcpy(g->outputs, values, n * sizeof *values);
    g->published = 1;
    return 1;
}

/* the values of references already checked; 0 (the model answers, overwriting any written) when
 * one of them is not an output */
static int from_copy(Guard *g, const fmi2ValueReference vr[], size_t nvr, void *value, int type) {
    if (!g->copy_valid || type == T_STRING) return 0;
    for (size_t i = 0; i < nvr; i++) {
        int k = OUT_SLOT[variable(vr[i]) - GUARD_VARS];
        if (k < 0) return 0;
        double x = g->outputs[k];
        if (type == T_REAL)
            ((fmi2Real *)value)[i] = x;
        else if (type == T_INTEGER)
            ((fmi2Integer *)value)[i] = (fmi2Integer)x;
        else
            ((fmi2Boolean *)value)[i] = x != 0.0 ? fmi2True : fmi2False;
    }
    return 1;
}

/* ================================================================== the FMI functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* pythonfmu's interpreter shutdown, once (hosts call it after the last fmi2FreeInstance: pythonfmu
 * frees a global at exit before its own unload hook uses it) */
void finalizePythonInterpreter(void) {
    pthread_mutex_lock(&lock);
    int first = !finalized;
    finalized = 1;
    pthread_mutex_unlock(&lock);
    if (first && pythonfmu_lib && P.finalize) P.finalize();
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Guard tmp;
    char dir[PATH_MAX], err[PATH_MAX + 200];
    const char *why = NULL;
    if (!functions) return NULL; /* nowhere to report */
    memset(&tmp, 0, sizeof tmp);
    tmp.host = *functions;
    if (!tmp.host.logger) tmp.host.logger = no_logger;
    tmp.name = (char *)(instanceName ? instanceName : "(null)");
    tmp.state = S_INSTANTIATED;
#define REFUSE(...)                                                  \
    do {                                                             \
        say(&tmp, fmi2Error, "fmi2Instantiate: " __VA_ARGS__);       \
        return NULL;                                                 \
    } while (0)
    if (!instanceName) REFUSE("instanceName is NULL");
    if (fmuType != fmi2CoSimulation)
        REFUSE("fmuType = %d is not supported; %s is a co-simulation FMU (fmi2CoSimulation = %d)", (int)fmuType,
               GUARD_MODEL, (int)fmi2CoSimulation);
    if (!fmuGUID || strcmp(fmuGUID, GUARD_GUID))
        REFUSE("GUID %s does not match this FMU's %s (a model description of another FMU or version?)",
               fmuGUID ? fmuGUID : "(null)", GUARD_GUID);
    if (!fmuResourceLocation) REFUSE("fmuResourceLocation is NULL");
    if (!uri_to_path(fmuResourceLocation, dir, sizeof dir, &why) || !check_resources(dir, &why))
        REFUSE("fmuResourceLocation '%s' is not usable: %s", fmuResourceLocation, why);
    pthread_mutex_lock(&lock);
    int ok = finalized ? 0 : load_pythonfmu(err, sizeof err);
    pthread_mutex_unlock(&lock);
    if (finalized) REFUSE("the embedded Python interpreter was finalised (finalizePythonInterpreter)");
    if (!ok) REFUSE("%s", err);
#undef REFUSE
    Guard *g = calloc(1, sizeof *g);
    if (!g) return NULL;
    *g = tmp;
    g->name = strdup(instanceName);
    g->logging = loggingOn == fmi2True;
    g->to_inner = *functions;
    g->to_inner.logger = from_model;
    g->to_inner.componentEnvironment = g;
    g->inner = P.fmi2Instantiate(instanceName, fmuType, fmuGUID, dir, &g->to_inner, visible, fmi2True);
    if (!g->inner) {
        say(g, fmi2Error, "fmi2Instantiate: pythonfmu could not create the instance (see the messages above)");
        free(g->name);
        free(g);
        return NULL;
    }
    pthread_mutex_lock(&lock);
    g->next = registry;
    registry = g;
    pthread_mutex_unlock(&lock);
    return g;
}

void fmi2FreeInstance(fmi2Component c) {
    Guard *g = find(c);
    if (!g) return;
    unregister(g);
    if (g->state == S_DEAD) return; /* leaked on purpose (rule 1); pythonfmu may still call its logger */
    P.fmi2FreeInstance(g->inner);
    for (size_t i = 0; i < g->n_categories; i++) free(g->categories[i]);
    free(g->categories);
    free(g->name);
    free(g);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", S_LIVE)
    if (nCategories && !categories) {
        say(g, fmi2Error, "fmi2SetDebugLogging: categories is NULL with nCategories = %zu; refused", nCategories);
        return fmi2Error;
    }
    char **copy = nCategories ? calloc(nCategories, sizeof *copy) : NULL;
    size_t n = 0;
    for (size_t i = 0; i < nCategories; i++)
        if (categories[i] && copy) copy[n++] = strdup(categories[i]);
    for (size_t i = 0; i < g->n_categories; i++) free(g->categories[i]);
    free(g->categories);
    g->categories = copy;
    g->n_categories = n;
    g->logging = loggingOn == fmi2True;
    return fmi2OK; /* applied here; pythonfmu keeps logging everything to the guard (rule 8) */
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment", S_INSTANTIATED)
    if (!isfinite(startTime) || startTime < 0) {
        say(g, fmi2Error, "fmi2SetupExperiment: startTime = %.17g s must be finite and >= 0; refused", startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime > startTime)) {
        say(g, fmi2Error, "fmi2SetupExperiment: stopTime = %.17g s must be finite and after startTime = %.17g s; "
            "refused", stopTime, startTime);
        return fmi2Error;
    }
    fmi2Status s = CALL(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (s <= fmi2Warning) {
        g->stop_defined = stopTimeDefined == fmi2True;
        g->stop_time = stopTime;
    }
    return s;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER("fmi2EnterInitializationMode", S_INSTANTIATED)
    fmi2Status s = CALL0(fmi2EnterInitializationMode);
    if (s <= fmi2Warning) g->state = S_INIT;
    return s;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", S_INIT)
    g->error[0] = 0;
    fmi2Status s = CALL0(fmi2ExitInitializationMode);
    if (s <= fmi2Discard) g->state = S_STEP;
    else if (s == fmi2Error) g->state = S_ERROR; /* refused parameters (logged by the model) */
    return s;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", S_STEP | S_ERROR)
    if (g->state == S_ERROR) { /* nothing to finish in the model */
        g->state = S_TERMINATED;
        return fmi2OK;
    }
    fmi2Status s = CALL0(fmi2Terminate);
    if (s <= fmi2Warning) g->state = S_TERMINATED;
    return s;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", S_LIVE)
    fmi2Status s = CALL0(fmi2Reset);
    if (s <= fmi2Warning) {
        g->state = S_INSTANTIATED;
        g->stop_defined = 0;
        g->error[0] = 0;
    }
    return s;
}

#define GET(fn, T, type)                                                                                     \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[]) {                   \
        ENTER(#fn, S_INIT | S_STEP | S_TERMINATED | S_ERROR)                                                 \
        if (!check_references(g, #fn, vr, nvr, value, type, 0)) return fmi2Error;                           \
        if (nvr && from_copy(g, vr, nvr, (void *)value, type)) return fmi2OK;                               \
        return nvr ? CALL(fn, vr, nvr, value) : fmi2OK;                                                      \
    }
GET(fmi2GetReal, fmi2Real, T_REAL)
GET(fmi2GetInteger, fmi2Integer, T_INTEGER)
GET(fmi2GetBoolean, fmi2Boolean, T_BOOLEAN)
GET(fmi2GetString, fmi2String, T_STRING)

#define SET(fn, T, type)                                                                                     \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const T value[]) {             \
        ENTER(#fn, S_INSTANTIATED | S_INIT | S_STEP)                                                         \
        if (!check_references(g, #fn, vr, nvr, value, type, 1)) return fmi2Error;                           \
        return nvr ? CALL(fn, vr, nvr, value) : fmi2OK;                                                      \
    }
SET(fmi2SetReal, fmi2Real, T_REAL)
SET(fmi2SetInteger, fmi2Integer, T_INTEGER)
SET(fmi2SetBoolean, fmi2Boolean, T_BOOLEAN)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER("fmi2SetString", S_INSTANTIATED | S_INIT | S_STEP)
    if (!check_references(g, "fmi2SetString", vr, nvr, value, T_STRING, 1)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const char *name = variable(vr[i])->name;
        if (!value[i]) {
            say(g, fmi2Error, "fmi2SetString: the value of %s is NULL; refused", name);
            return fmi2Error;
        }
        if (!valid_utf8((const unsigned char *)value[i])) {
            say(g, fmi2Error, "fmi2SetString: the value of %s is not valid UTF-8; refused", name);
            return fmi2Error;
        }
    }
    return nvr ? CALL(fmi2SetString, vr, nvr, value) : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER("fmi2DoStep", S_STEP)
    if (!isfinite(t) || !isfinite(h) || !(h > 0)) {
        say(g, fmi2Error, "fmi2DoStep: currentCommunicationPoint = %.17g s and communicationStepSize = %.17g s must "
            "be finite, with a step > 0; refused, the instance is unchanged", t, h);
        return fmi2Error;
    }
    if (g->stop_defined && t + h > g->stop_time + 1e-9 * fmax(1.0, fabs(g->stop_time))) {
        say(g, fmi2Error, "fmi2DoStep: t + h = %.17g s is past the stop time %.17g s set in fmi2SetupExperiment; "
            "refused, the instance is unchanged", t + h, g->stop_time);
        return fmi2Error;
    }
    /* a step the model refuses or fails comes back as fmi2Discard with the state rolled back: the
     * instance stays usable and a master may retry with another step */
    pthread_once(&slots_once, make_slots);
    Guard *outer = stepping;
    stepping = g;
    g->published = 0;
    fmi2Status s = CALL(fmi2DoStep, t, h, noSetFMUStatePriorToCurrentPoint);
    stepping = outer;
    g->copy_valid = s <= fmi2Warning && g->published && g->state == S_STEP;
    return s;
}

/* ------------------------------------------------------------------ FMU states */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2GetFMUstate", S_INIT | S_STEP | S_TERMINATED | S_ERROR)
    if (!state) {
        say(g, fmi2Error, "fmi2GetFMUstate: FMUstate is NULL; refused");
        return fmi2Error;
    }
    return CALL(fmi2GetFMUstate, state);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER("fmi2SetFMUstate", S_STEP | S_TERMINATED | S_ERROR)
    if (!state) {
        say(g, fmi2Error, "fmi2SetFMUstate: FMUstate is NULL; refused");
        return fmi2Error;
    }
    g->error[0] = 0;
    fmi2Status s = CALL(fmi2SetFMUstate, state);
    if (s <= fmi2Warning) g->state = S_STEP; /* restored (the model logs an error and changes nothing otherwise) */
    return s;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Guard *g = find(c);
    if (!g) return fmi2Error;
    if (!state || !*state) return fmi2OK;
    if (g->state == S_DEAD) return fmi2OK; /* leaked with the instance */
    return CALL(fmi2FreeFMUstate, state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize", S_LIVE)
    if (!state || !size) {
        say(g, fmi2Error, "fmi2SerializedFMUstateSize: NULL argument; refused");
        return fmi2Error;
    }
    return CALL(fmi2SerializedFMUstateSize, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    size_t actual = 0;
    ENTER("fmi2SerializeFMUstate", S_LIVE)
    if (!state || !bytes) {
        say(g, fmi2Error, "fmi2SerializeFMUstate: NULL argument; refused");
        return fmi2Error;
    }
    fmi2Status s = CALL(fmi2SerializedFMUstateSize, state, &actual);
    if (s > fmi2Warning) return s;
    if (size != actual) { /* pythonfmu would copy `size` bytes out of a buffer of `actual` bytes */
        say(g, fmi2Error, "fmi2SerializeFMUstate: size = %zu differs from fmi2SerializedFMUstateSize = %zu; refused",
            size, actual);
        return fmi2Error;
    }
    return CALL(fmi2SerializeFMUstate, state, bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    ENTER("fmi2DeSerializeFMUstate", S_LIVE)
    if (!state || (size && !bytes)) {
        say(g, fmi2Error, "fmi2DeSerializeFMUstate: NULL argument; refused");
        return fmi2Error;
    }
    const char *why = bad_envelope((const unsigned char *)bytes, size);
    if (why) {
        say(g, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes refused: %s", size, why);
        return fmi2Error;
    }
    return CALL(fmi2DeSerializeFMUstate, bytes, size, state);
}

/* ------------------------------------------------------------------ not supported by this FMU */
static fmi2Status unsupported(fmi2Component c, const char *fn, const char *why) {
    ENTER(fn, S_LIVE)
    say(g, fmi2Error, "%s: %s", fn, why);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative", "not provided (providesDirectionalDerivative = false)");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "not provided (canInterpolateInputs = false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder = 0)");
}
fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending here");
}

/* ------------------------------------------------------------------ status queries
 * Answered by pythonfmu without Python.  FMPy asks fmi2GetBooleanStatus(fmi2Terminated) after a
 * discarded step and retries the same step forever unless it is true: pythonfmu sets it after a
 * refused step, and fmi2GetRealStatus(fmi2LastSuccessfulTime) is then the time before that step. */
#define STATUS(fn, T)                                                                                        \
    fmi2Status fn(fmi2Component c, const fmi2StatusKind kind, T *value) {                                    \
        ENTER(#fn, S_INIT | S_STEP | S_TERMINATED | S_ERROR)                                                 \
        if (!value) {                                                                                        \
            say(g, fmi2Error, #fn ": value is NULL; refused");                                              \
            return fmi2Error;                                                                                \
        }                                                                                                    \
        fmi2Status s = P.fn(g->inner, kind, value);                                                          \
        if (s > fmi2Warning) say(g, s, #fn ": status kind %d is not available", (int)kind);                \
        return s > fmi2Warning ? fmi2Discard : s; /* no such status: not an error of the instance */         \
    }
STATUS(fmi2GetStatus, fmi2Status)
STATUS(fmi2GetRealStatus, fmi2Real)
STATUS(fmi2GetIntegerStatus, fmi2Integer)
STATUS(fmi2GetBooleanStatus, fmi2Boolean)
STATUS(fmi2GetStringStatus, fmi2String)
