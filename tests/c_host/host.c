/* A small FMI 2.0 co-simulation host for the DroopStopBlade FMU (compiled by the tests with gcc).
 *
 *   host <extracted FMU dir (absolute)> <guid> <n steps> <step [s]> <vr init.hingeAngle> <beta0 [rad]>
 *        <vr hinge.angle> <vr tip.deflection> <vr droopStop.contacts>
 *
 * dlopen()s binaries/linux64/DroopStopBlade.so, runs fmi2Instantiate ... fmi2DoStep ... fmi2GetReal on
 * the FMPy time grid (t_k = k h, step t_{k+1} - t_k) and prints one line per 100 steps and the last:
 *   t=<t> hinge=<rad> tip=<m> contacts=<n>
 * The FMU binary does not link libpython: run with LD_PRELOAD=<libpython3.x.so.1.0> and the venv's bin
 * first on PATH (the embedded interpreter finds its environment through python3 on PATH).
 * finalizePythonInterpreter() is called once after fmi2FreeInstance: pythonfmu frees a global at exit
 * before its own unload hook uses it, which corrupts the heap unless the interpreter is finalised first.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    va_list ap;
    (void)env;
    va_start(ap, msg);
    printf("[log %s status=%d %s] ", inst, (int)st, cat ? cat : "");
    vprintf(msg, ap);
    printf("\n");
    va_end(ap);
}

#define LOAD(name)                                          \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);     \
    if (!name) {                                            \
        fprintf(stderr, "missing symbol %s\n", #name);      \
        return 2;                                           \
    }
#define CHECK(call)                                                         \
    do {                                                                    \
        fmi2Status s_ = (call);                                             \
        if (s_ > fmi2Warning) {                                             \
            fprintf(stderr, "%s returned status %d\n", #call, (int)s_);     \
            return 3;                                                       \
        }                                                                   \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 10) {
        fprintf(stderr, "usage: %s dir guid nsteps step vr_beta0 beta0 vr_hinge vr_tip vr_contacts\n", argv[0]);
        return 1;
    }
    const char *dir = argv[1], *guid = argv[2];
    int nsteps = atoi(argv[3]);
    double h = atof(argv[4]);
    fmi2ValueReference vr_beta0 = (fmi2ValueReference)atoi(argv[5]);
    fmi2Real beta0 = atof(argv[6]);
    fmi2ValueReference out[2] = {(fmi2ValueReference)atoi(argv[7]), (fmi2ValueReference)atoi(argv[8])};
    fmi2ValueReference vr_contacts = (fmi2ValueReference)atoi(argv[9]);
    char path[4096], res[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/DroopStopBlade.so", dir);
    snprintf(res, sizeof res, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 2;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal)
    LOAD(fmi2GetInteger) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("chost", fmi2CoSimulation, guid, res, &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 3;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, nsteps * h));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2SetReal(c, &vr_beta0, 1, &beta0));
    CHECK(fmi2ExitInitializationMode(c));
    fmi2Real y[2];
    fmi2Integer contacts = 0;
    for (int k = 0; k < nsteps; k++) {
        double t = k * h, t1 = (k + 1) * h;
        CHECK(fmi2DoStep(c, t, t1 - t, fmi2True));
        if ((k + 1) % 100 == 0 || k + 1 == nsteps) {
            CHECK(fmi2GetReal(c, out, 2, y));
            CHECK(fmi2GetInteger(c, &vr_contacts, 1, &contacts));
            printf("t=%.17g hinge=%.17g tip=%.17g contacts=%d\n", t1, y[0], y[1], (int)contacts);
        }
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    void (*finalize)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    if (finalize) finalize();
    fflush(stdout);
    return 0;
}
