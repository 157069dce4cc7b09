/* FMI 2.0 (Model Exchange and Co-Simulation) over model.h: a4wd1-codegen's wrapper of the
 * generated functions. Compiled against the standard's fmi2Functions.h. */
#include "fmi2Functions.h"
#include "model.h"

typedef struct {
    Model* m;
    fmi2Type type;
    char* name;
    fmi2CallbackFunctions cb;
    int logging;
    int terminated;
} Instance;

typedef struct {
    double v[NV];
    int initialized;
} Snapshot;

static void log_error(Instance* s, const char* message) {
    /* the message is the format: importers that do not expand a format's arguments still get it */
    if (!s || !s->cb.logger) return;
    if (strchr(message, '%'))
        s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Error, "logStatusError", "%s", message);
    else
        s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Error, "logStatusError", message);
}

static fmi2Status fail(Instance* s) {
    log_error(s, s->m->message);
    return fmi2Error;
}

#define INSTANCE Instance* s = (Instance*)c; if (!s) return fmi2Error

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    INSTANCE;
    (void)nCategories; (void)categories;
    s->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance* s;
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !instanceName) return NULL;
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "GUID: not this FMU's (" INSTANTIATION_TOKEN ")");
        return NULL;
    }
#if !HAS_CS
    if (fmuType == fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "this FMU was built for model exchange only");
        return NULL;
    }
#endif
#if !HAS_ME
    if (fmuType == fmi2ModelExchange) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "this FMU was built for co-simulation only");
        return NULL;
    }
#endif
    s = (Instance*)calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->m = model_new();
    s->name = (char*)malloc(strlen(instanceName) + 1);
    if (!s->m || !s->name) {
        model_free(s->m); free(s->name); free(s);
        return NULL;
    }
    strcpy(s->name, instanceName);
    s->type = fmuType;
    s->cb = *functions;
    s->logging = loggingOn;
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance* s = (Instance*)c;
    if (!s) return;
    model_free(s->m);
    free(s->name);
    free(s);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    s->m->v[VR_TIME] = startTime;
    s->m->fresh = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { INSTANCE; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INSTANCE;
    if (s->type == fmi2CoSimulation && check_step(s->m)) return fail(s);
    s->m->initialized = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { INSTANCE; s->terminated = 1; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE;
    model_reset(s->m);
    s->terminated = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    INSTANCE;
    for (i = 0; i < nvr; i++)
        if (model_get(s->m, vr[i], &value[i])) return fail(s);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    INSTANCE;
    for (i = 0; i < nvr; i++)
        if (model_set(s->m, vr[i], value[i])) return fail(s);
    return fmi2OK;
}

#define NO_VARIABLES(kind, T, CONST)                                                                      \
    fmi2Status fmi2Get##kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[]) {     \
        INSTANCE;                                                                                         \
        (void)vr; (void)value;                                                                            \
        if (nvr == 0) return fmi2OK;                                                                      \
        log_error(s, "this FMU has no " #kind " variables");                                              \
        return fmi2Error;                                                                                 \
    }                                                                                                     \
    fmi2Status fmi2Set##kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CONST T value[]) { \
        INSTANCE;                                                                                         \
        (void)vr; (void)value;                                                                            \
        if (nvr == 0) return fmi2OK;                                                                      \
        log_error(s, "this FMU has no " #kind " variables");                                              \
        return fmi2Error;                                                                                 \
    }
NO_VARIABLES(Integer, fmi2Integer, const)
NO_VARIABLES(Boolean, fmi2Boolean, const)
NO_VARIABLES(String, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    Snapshot* snap;
    INSTANCE;
    snap = *FMUstate ? (Snapshot*)*FMUstate : (Snapshot*)malloc(sizeof(Snapshot));
    if (!snap) return fmi2Error;
    memcpy(snap->v, s->m->v, sizeof(snap->v));
    snap->initialized = s->m->initialized;
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const Snapshot* snap = (const Snapshot*)FMUstate;
    INSTANCE;
    if (!snap) return fmi2Error;
    memcpy(s->m->v, snap->v, sizeof(snap->v));
    s->m->initialized = snap->initialized;
    s->m->fresh = 0;
    s->m->checked_step = 0;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    INSTANCE;
    if (FMUstate) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
    INSTANCE;
    (void)FMUstate;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    INSTANCE;
    if (!FMUstate || size != sizeof(Snapshot)) return fmi2Error;
    memcpy(serializedState, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate* FMUstate) {
    Snapshot* snap;
    INSTANCE;
    if (size != sizeof(Snapshot)) {
        log_error(s, "serialized FMU state: wrong size for this FMU");
        return fmi2Error;
    }
    snap = (Snapshot*)malloc(sizeof(Snapshot));
    if (!snap) return fmi2Error;
    memcpy(snap, serializedState, sizeof(Snapshot));
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    INSTANCE;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    log_error(s, "directional derivatives are not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) { INSTANCE; return fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    INSTANCE;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { INSTANCE; return fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    INSTANCE;
    s->m->v[VR_TIME] = time;
    s->m->fresh = 0;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    INSTANCE;
    if (nx != NX) {
        snprintf(s->m->message, sizeof(s->m->message), "nx = %zu: this FMU has %d states", nx, NX);
        return fail(s);
    }
    memcpy(s->m->v + VR_X, x, sizeof(double) * NX);
    s->m->fresh = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    INSTANCE;
    if (nx != NX) {
        snprintf(s->m->message, sizeof(s->m->message), "nx = %zu: this FMU has %d states", nx, NX);
        return fail(s);
    }
    if (model_update(s->m)) {
        snprintf(s->m->message, sizeof(s->m->message), "the generated model failed at t = %g s", s->m->v[VR_TIME]);
        return fail(s);
    }
    memcpy(derivatives, s->m->v + VR_DX, sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    INSTANCE;
    (void)eventIndicators;
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    INSTANCE;
    if (nx != NX) return fmi2Error;
    memcpy(x, s->m->v + VR_X, sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    INSTANCE;
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    log_error(s, "input derivatives are not used (canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    INSTANCE;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    log_error(s, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (s->type != fmi2CoSimulation) {
        log_error(s, "fmi2DoStep: the instance is a model-exchange one");
        return fmi2Error;
    }
    if (model_do_step(s->m, currentCommunicationPoint, communicationStepSize)) return fail(s);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { INSTANCE; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* value) {
    INSTANCE;
    (void)k;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* value) {
    INSTANCE;
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = s->m->v[VR_TIME];
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* value) {
    INSTANCE; (void)k; (void)value; return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* value) {
    INSTANCE;
    if (k != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* value) {
    INSTANCE; (void)k; (void)value; return fmi2Discard;
}
