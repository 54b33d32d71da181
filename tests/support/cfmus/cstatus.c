/* CStatus: a minimal FMI 2.0 co-simulation FMU that returns the statuses a pythonfmu
 * FMU cannot (discard with or without fmi2Terminated, warning without a log message,
 * pending), or crashes (segfault, _exit) or hangs in C, once its time reaches `at`.
 *
 * Variables: y (Real output, vr 0) = the time reached; mode (Integer parameter, vr 1);
 * at (Real parameter, vr 2) [s]; polls (Integer parameter, vr 3): how many
 * fmi2GetStatus(fmi2DoStepStatus) calls answer pending before the step completes;
 * last (Real parameter, vr 4) [s]: the fmi2LastSuccessfulTime reported on termination
 * (negative: `at`).
 *
 * Modes: 0 normal; 1 discard + terminated; 2 discard only; 3 warning status (nothing
 * logged); 4 pending, then OK; 5 pending, then discard; 6 segfault; 7 _exit(3);
 * 8 hang in C; 9 warning status with a logged warning message.
 */
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <time.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackFunctions cb;
    fmi2String name;
    fmi2Real t, y, at, last;
    fmi2Integer mode, polls, polled;
    fmi2Boolean terminated, pending;
    fmi2Status async_result;
} Instance;

#define UNUSED(x) (void)(x)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    UNUSED(c); UNUSED(on); UNUSED(n); UNUSED(cat); return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions* cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    UNUSED(type); UNUSED(guid); UNUSED(resources); UNUSED(visible); UNUSED(logging);
    Instance* inst = (Instance*)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *cb;
    inst->name = name;
    inst->at = 1e300;
    inst->last = -1.0;
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    UNUSED(tolDef); UNUSED(tol); UNUSED(stopDef); UNUSED(stop);
    Instance* inst = (Instance*)c;
    inst->t = start; inst->y = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { UNUSED(c); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { UNUSED(c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { UNUSED(c); return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { UNUSED(c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance* inst = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = inst->y; break;
        case 2: v[i] = inst->at; break;
        case 4: v[i] = inst->last; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance* inst = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) v[i] = inst->mode;
        else if (vr[i] == 3) v[i] = inst->polls;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance* inst = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) inst->at = v[i];
        else if (vr[i] == 4) inst->last = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance* inst = (Instance*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) inst->mode = v[i];
        else if (vr[i] == 3) inst->polls = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) {
    UNUSED(c); UNUSED(s); UNUSED(n); return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    UNUSED(c); UNUSED(s); UNUSED(b); UNUSED(n); return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) {
    UNUSED(c); UNUSED(b); UNUSED(n); UNUSED(s); return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    UNUSED(c); UNUSED(u); UNUSED(nu); UNUSED(z); UNUSED(nz); UNUSED(dv); UNUSED(dz);
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(o); UNUSED(v); return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(o); UNUSED(v); return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    UNUSED(noPrior);
    Instance* inst = (Instance*)c;
    fmi2Real end = t + h;
    if (inst->mode == 0 || end < inst->at - 1e-12) {
        inst->t = end; inst->y = end;
        return fmi2OK;
    }
    switch (inst->mode) {
    case 1:
        inst->terminated = fmi2True;
        inst->t = inst->last >= 0 ? inst->last : inst->at;
        inst->y = inst->t;
        return fmi2Discard;
    case 2:
        inst->t = t;  /* nothing of the step was done */
        return fmi2Discard;
    case 3:
        inst->t = end; inst->y = end;
        return fmi2Warning;
    case 9:
        inst->t = end; inst->y = end;
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, fmi2Warning, "logWarning",
                        "CStatus: step past at");
        return fmi2Warning;
    case 4: case 5:
        inst->pending = fmi2True;
        inst->polled = 0;
        inst->async_result = inst->mode == 4 ? fmi2OK : fmi2Discard;
        inst->t = end; inst->y = end;
        if (inst->mode == 5) { inst->t = t; inst->y = t; }
        return fmi2Pending;
    case 6:
        return (fmi2Status)(*(volatile int*)0);  /* segmentation fault */
    case 7:
        _exit(3);
    case 8:
        for (;;) {  /* hang: a C loop that no Python signal handler can interrupt */
            struct timespec pause = {0, 10000000};
            nanosleep(&pause, NULL);
        }
    default:
        return fmi2Error;
    }
}
fmi2Status fmi2CancelStep(fmi2Component c) { ((Instance*)c)->pending = fmi2False; return fmi2OK; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    Instance* inst = (Instance*)c;
    if (s != fmi2DoStepStatus) return fmi2Discard;
    if (inst->pending && inst->polled++ < inst->polls) { *value = fmi2Pending; return fmi2OK; }
    inst->pending = fmi2False;
    *value = inst->async_result;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    Instance* inst = (Instance*)c;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = inst->t;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    UNUSED(c); UNUSED(s); UNUSED(value); return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    Instance* inst = (Instance*)c;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = inst->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    UNUSED(c); UNUSED(s); UNUSED(value); return fmi2Discard;
}
