/* FMI 3.0 (Model Exchange and Co-Simulation) over model.h: a4wd1-codegen's wrapper of the
 * generated functions. Compiled against the standard's fmi3Functions.h. */
#include "fmi3Functions.h"
#include "model.h"

typedef enum { ME, CS } Kind;

typedef struct {
    Model* m;
    Kind kind;
    char* name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
} Instance;

typedef struct {
    double v[NV];
    int initialized;
} Snapshot;

static void log_error(Instance* s, const char* message) {
    if (s && s->log) s->log(s->env, fmi3Error, "logStatusError", message);
}

static fmi3Status fail(Instance* s) {
    log_error(s, s->m->message);
    return fmi3Error;
}

#define INSTANCE Instance* s = (Instance*)instance; if (!s) return fmi3Error

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    INSTANCE;
    (void)nCategories; (void)categories;
    s->logging = loggingOn;
    return fmi3OK;
}

static Instance* instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn, Kind kind,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    Instance* s;
    if (!instanceName) return NULL;
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "instantiation token: not this FMU's");
        return NULL;
    }
    if ((kind == CS && !HAS_CS) || (kind == ME && !HAS_ME)) {
        if (log) log(env, fmi3Error, "logStatusError",
                     kind == CS ? "this FMU was built for model exchange only" : "this FMU was built for co-simulation only");
        return NULL;
    }
    s = (Instance*)calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->m = model_new();
    s->name = (char*)malloc(strlen(instanceName) + 1);
    if (!s->m || !s->name) {
        model_free(s->m); free(s->name); free(s);
        return NULL;
    }
    strcpy(s->name, instanceName);
    s->kind = kind;
    s->env = env;
    s->log = log;
    s->logging = loggingOn;
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, ME, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate(instanceName, instantiationToken, loggingOn, CS, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "scheduled execution is not provided");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance* s = (Instance*)instance;
    if (!s) return;
    model_free(s->m);
    free(s->name);
    free(s);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    s->m->v[VR_TIME] = startTime;
    s->m->fresh = 0;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE;
    if (s->kind == CS && check_step(s->m)) return fail(s);
    s->m->initialized = 1;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { INSTANCE; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance instance) { INSTANCE; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE;
    model_reset(s->m);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    size_t i;
    INSTANCE;
    if (nValues != nValueReferences) {
        snprintf(s->m->message, sizeof(s->m->message), "nValues = %zu: expected %zu (scalars only)", nValues, nValueReferences);
        return fail(s);
    }
    for (i = 0; i < nValueReferences; i++)
        if (model_get(s->m, valueReferences[i], &values[i])) return fail(s);
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    size_t i;
    INSTANCE;
    if (nValues != nValueReferences) {
        snprintf(s->m->message, sizeof(s->m->message), "nValues = %zu: expected %zu (scalars only)", nValues, nValueReferences);
        return fail(s);
    }
    for (i = 0; i < nValueReferences; i++)
        if (model_set(s->m, valueReferences[i], values[i])) return fail(s);
    return fmi3OK;
}

#define NO_VARIABLES(kind, T)                                                                                  \
    fmi3Status fmi3Get##kind(fmi3Instance instance, const fmi3ValueReference valueReferences[],                \
                             size_t nValueReferences, T values[], size_t nValues) {                            \
        INSTANCE;                                                                                              \
        (void)valueReferences; (void)values; (void)nValues;                                                    \
        if (nValueReferences == 0) return fmi3OK;                                                              \
        log_error(s, "this FMU has no " #kind " variables");                                                   \
        return fmi3Error;                                                                                      \
    }                                                                                                          \
    fmi3Status fmi3Set##kind(fmi3Instance instance, const fmi3ValueReference valueReferences[],                \
                             size_t nValueReferences, const T values[], size_t nValues) {                      \
        INSTANCE;                                                                                              \
        (void)valueReferences; (void)values; (void)nValues;                                                    \
        if (nValueReferences == 0) return fmi3OK;                                                              \
        log_error(s, "this FMU has no " #kind " variables");                                                   \
        return fmi3Error;                                                                                      \
    }
NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(Int32, fmi3Int32)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    INSTANCE;
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return fmi3OK;
    log_error(s, "this FMU has no Binary variables");
    return fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    INSTANCE;
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return fmi3OK;
    log_error(s, "this FMU has no Binary variables");
    return fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    INSTANCE;
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return fmi3OK;
    log_error(s, "this FMU has no clocks");
    return fmi3Error;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    INSTANCE;
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return fmi3OK;
    log_error(s, "this FMU has no clocks");
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies) {
    INSTANCE;
    (void)valueReference; (void)nDependencies;
    log_error(s, "variable dependencies: see the ModelStructure of modelDescription.xml");
    return fmi3Error;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    INSTANCE;
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    log_error(s, "variable dependencies: see the ModelStructure of modelDescription.xml");
    return fmi3Error;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
    Snapshot* snap;
    INSTANCE;
    snap = *FMUState ? (Snapshot*)*FMUState : (Snapshot*)malloc(sizeof(Snapshot));
    if (!snap) return fmi3Error;
    memcpy(snap->v, s->m->v, sizeof(snap->v));
    snap->initialized = s->m->initialized;
    *FMUState = snap;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    const Snapshot* snap = (const Snapshot*)FMUState;
    INSTANCE;
    if (!snap) return fmi3Error;
    memcpy(s->m->v, snap->v, sizeof(snap->v));
    s->m->initialized = snap->initialized;
    s->m->fresh = 0;
    s->m->checked_step = 0;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
    INSTANCE;
    if (FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size) {
    INSTANCE;
    (void)FMUState;
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    INSTANCE;
    if (!FMUState || size != sizeof(Snapshot)) return fmi3Error;
    memcpy(serializedState, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState* FMUState) {
    Snapshot* snap;
    INSTANCE;
    if (size != sizeof(Snapshot)) {
        log_error(s, "serialized FMU state: wrong size for this FMU");
        return fmi3Error;
    }
    snap = (Snapshot*)malloc(sizeof(Snapshot));
    if (!snap) return fmi3Error;
    memcpy(snap, serializedState, sizeof(Snapshot));
    *FMUState = snap;
    return fmi3OK;
}

#define DERIVATIVE_ARGS const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], \
    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity
#define DERIVATIVE_UNUSED (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; \
    (void)sensitivity; (void)nSensitivity

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, DERIVATIVE_ARGS) {
    INSTANCE;
    DERIVATIVE_UNUSED;
    log_error(s, "directional derivatives are not provided (providesDirectionalDerivatives = false)");
    return fmi3Error;
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, DERIVATIVE_ARGS) {
    INSTANCE;
    DERIVATIVE_UNUSED;
    log_error(s, "adjoint derivatives are not provided (providesAdjointDerivatives = false)");
    return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE;
    log_error(s, "this FMU has no structural parameters");
    return fmi3Error;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE;
    log_error(s, "this FMU has no structural parameters");
    return fmi3Error;
}

static fmi3Status no_clocks(Instance* s) {
    log_error(s, "this FMU has no clocks");
    return fmi3Error;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier q[]) {
    INSTANCE;
    (void)vr; (void)n; (void)intervals; (void)q;
    return no_clocks(s);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier q[]) {
    INSTANCE;
    (void)vr; (void)n; (void)counters; (void)resolutions; (void)q;
    return no_clocks(s);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[]) {
    INSTANCE;
    (void)vr; (void)n; (void)shifts;
    return no_clocks(s);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    INSTANCE;
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return no_clocks(s);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    INSTANCE;
    (void)vr; (void)n; (void)intervals;
    return no_clocks(s);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    INSTANCE;
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return no_clocks(s);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 shifts[]) {
    INSTANCE;
    (void)vr; (void)n; (void)shifts;
    return no_clocks(s);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    INSTANCE;
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return no_clocks(s);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { INSTANCE; return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation,
                                    fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged,
                                    fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) {
    INSTANCE;
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* Model Exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { INSTANCE; return fmi3OK; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE;
    s->m->v[VR_TIME] = time;
    s->m->fresh = 0;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != NX) {
        snprintf(s->m->message, sizeof(s->m->message), "nContinuousStates = %zu: this FMU has %d", nContinuousStates, NX);
        return fail(s);
    }
    memcpy(s->m->v + VR_X, continuousStates, sizeof(double) * NX);
    s->m->fresh = 0;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != NX) {
        snprintf(s->m->message, sizeof(s->m->message), "nContinuousStates = %zu: this FMU has %d", nContinuousStates, NX);
        return fail(s);
    }
    if (model_update(s->m)) {
        snprintf(s->m->message, sizeof(s->m->message), "the generated model failed at t = %g s", s->m->v[VR_TIME]);
        return fail(s);
    }
    memcpy(derivatives, s->m->v + VR_DX, sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    INSTANCE;
    (void)eventIndicators;
    return nEventIndicators == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != NX) return fmi3Error;
    memcpy(continuousStates, s->m->v + VR_X, sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    size_t i;
    INSTANCE;
    for (i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) {
    INSTANCE;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) {
    INSTANCE;
    *nContinuousStates = NX;
    return fmi3OK;
}

/* Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { INSTANCE; return fmi3OK; }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    INSTANCE;
    (void)valueReferences; (void)orders; (void)values; (void)nValues;
    if (nValueReferences == 0) return fmi3OK;
    log_error(s, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
    return fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded,
                      fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    if (s->kind != CS) {
        log_error(s, "fmi3DoStep: the instance is a model-exchange one");
        return fmi3Error;
    }
    if (model_do_step(s->m, currentCommunicationPoint, communicationStepSize)) {
        *lastSuccessfulTime = currentCommunicationPoint;
        return fail(s);
    }
    *lastSuccessfulTime = s->m->v[VR_TIME];
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    INSTANCE;
    (void)clockReference; (void)activationTime;
    log_error(s, "scheduled execution is not provided");
    return fmi3Error;
}
