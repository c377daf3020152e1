/*
 * fmi2_cs.c - generic FMI 2.0 co-simulation wrapper around one model (see model.h).
 * Written for the swarm project; compiled together with exactly one model file.
 *
 * doStep(t, h): the inputs w are held constant over [t, t + h] (zero-order hold) and x' = f(x, w)
 * is integrated with classical RK4 using n = ceil(h / max_step - 1e-9) equal sub-steps of h / n:
 *
 *   k1 = f(x), k2 = f(x + dt/2 k1), k3 = f(x + dt/2 k2), k4 = f(x + dt k3)
 *   x <- x + dt/6 (k1 + 2 k2 + 2 k3 + k4)
 *
 * All state lives in the instance; there is no global mutable state, so instances are independent.
 * Compile-time definition required: MODEL_GUID (string literal, must match modelDescription.xml).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#ifndef MODEL_GUID
#error "compile with -DMODEL_GUID=\"{...}\""
#endif

#ifndef DEFAULT_MAX_STEP
#error "compile with -DDEFAULT_MAX_STEP=... (plant_fmu.build passes plant_fmu.models.DEFAULT_MAX_STEP)"
#endif
#define MAX_SUBSTEPS 1e9
#define TIME_TOLERANCE 1e-9

typedef enum { ST_INSTANTIATED, ST_INITIALIZATION, ST_STEP, ST_TERMINATED, ST_ERROR } ModelState;

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    fmi2ComponentEnvironment env;
    char *name;
    int logging_on;
    ModelState state;
    double time;
    double max_step;
    double *x;  /* model_nx states */
    double *w;  /* model_nw inputs */
    double *x0; /* model_nx initial states */
    double *k1, *k2, *k3, *k4, *xt; /* RK4 scratch, model_nx each */
} Instance;

/* ----------------------------------------------------------------------------- helpers */

static void log_message(const Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char text[512];
    char escaped[1024];
    size_t i, j;
    va_list ap;
    if (c == NULL || c->logger == NULL) {
        return;
    }
    if (status == fmi2OK && !c->logging_on) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* the message is passed as a printf format: escape '%' */
    for (i = 0, j = 0; text[i] != '\0' && j + 2 < sizeof escaped; ++i) {
        escaped[j++] = text[i];
        if (text[i] == '%') {
            escaped[j++] = '%';
        }
    }
    escaped[j] = '\0';
    c->logger(c->env, c->name, status, category, escaped);
}

#define FAIL(c, ...)                                                  \
    do {                                                              \
        log_message((c), fmi2Error, "logStatusError", __VA_ARGS__);   \
        return fmi2Error;                                             \
    } while (0)

static int nvars(void) { return 2 * model_nx + model_nw + 1; }
static int vr_input(void) { return model_nx; }
static int vr_x0(void) { return model_nx + model_nw; }
static int vr_max_step(void) { return 2 * model_nx + model_nw; }

static void set_defaults(Instance *c)
{
    int i;
    for (i = 0; i < model_nx; ++i) {
        c->x[i] = 0.0;
        c->x0[i] = 0.0;
    }
    for (i = 0; i < model_nw; ++i) {
        c->w[i] = 0.0;
    }
    c->max_step = DEFAULT_MAX_STEP;
    c->time = 0.0;
}

static fmi2Status check_instance(const Instance *c)
{
    return c == NULL ? fmi2Error : fmi2OK;
}

static void rk4_substep(Instance *c, double dt)
{
    const int n = model_nx;
    int i;
    model_derivatives(c->x, c->w, c->k1);
    for (i = 0; i < n; ++i) c->xt[i] = c->x[i] + 0.5 * dt * c->k1[i];
    model_derivatives(c->xt, c->w, c->k2);
    for (i = 0; i < n; ++i) c->xt[i] = c->x[i] + 0.5 * dt * c->k2[i];
    model_derivatives(c->xt, c->w, c->k3);
    for (i = 0; i < n; ++i) c->xt[i] = c->x[i] + dt * c->k3[i];
    model_derivatives(c->xt, c->w, c->k4);
    for (i = 0; i < n; ++i) {
        c->x[i] += dt / 6.0 * (c->k1[i] + 2.0 * c->k2[i] + 2.0 * c->k3[i] + c->k4[i]);
    }
}

/* ----------------------------------------------------------------------------- common functions */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    Instance *c = (Instance *)comp;
    (void)nCategories;
    (void)categories;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    c->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn)
{
    Instance tmp;
    Instance *c;
    double *block;
    size_t name_len;
    const int nx = model_nx;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = functions->logger;
    tmp.env = functions->componentEnvironment;
    tmp.name = (char *)(instanceName != NULL ? instanceName : "?");
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_message(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_message(&tmp, fmi2Error, "logStatusError",
                    "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_message(&tmp, fmi2Error, "logStatusError",
                    "fmi2Instantiate: GUID %s does not match the FMU's GUID %s",
                    fmuGUID != NULL ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    block = (double *)functions->allocateMemory((size_t)(7 * nx + model_nw), sizeof(double));
    name_len = strlen(instanceName);
    tmp.name = (char *)functions->allocateMemory(name_len + 1, 1);
    if (c == NULL || block == NULL || tmp.name == NULL) {
        if (c != NULL) functions->freeMemory(c);
        if (block != NULL) functions->freeMemory(block);
        if (tmp.name != NULL) functions->freeMemory(tmp.name);
        tmp.name = (char *)instanceName;
        log_message(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(tmp.name, instanceName, name_len + 1);
    *c = tmp;
    c->allocate = functions->allocateMemory;
    c->release = functions->freeMemory;
    c->logging_on = loggingOn ? 1 : 0;
    c->state = ST_INSTANTIATED;
    c->x = block;
    c->x0 = block + nx;
    c->k1 = block + 2 * nx;
    c->k2 = block + 3 * nx;
    c->k3 = block + 4 * nx;
    c->k4 = block + 5 * nx;
    c->xt = block + 6 * nx;
    c->w = block + 7 * nx;
    set_defaults(c);
    log_message(c, fmi2OK, "logEvents", "fmi2Instantiate: %d states, %d inputs", model_nx, model_nw);
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    fmi2CallbackFreeMemory release;
    if (c == NULL) return;
    release = c->release;
    release(c->x);
    release(c->name);
    release(c);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (c->state != ST_INSTANTIATED) FAIL(c, "fmi2SetupExperiment: only allowed after fmi2Instantiate");
    if (!isfinite(startTime)) FAIL(c, "fmi2SetupExperiment: start time is not finite");
    c->time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (c->state != ST_INSTANTIATED) FAIL(c, "fmi2EnterInitializationMode: only allowed after fmi2Instantiate");
    c->state = ST_INITIALIZATION;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    int i;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (c->state != ST_INITIALIZATION) FAIL(c, "fmi2ExitInitializationMode: not in initialization mode");
    for (i = 0; i < model_nx; ++i) c->x[i] = c->x0[i];
    c->state = ST_STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (c->state != ST_STEP && c->state != ST_ERROR) FAIL(c, "fmi2Terminate: not in step mode");
    c->state = ST_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    set_defaults(c);
    c->state = ST_INSTANTIATED;
    return fmi2OK;
}

/* ----------------------------------------------------------------------------- get / set */

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(c, "fmi2GetReal: NULL array");
    for (i = 0; i < nvr; ++i) {
        const int r = (int)vr[i];
        if (vr[i] >= (fmi2ValueReference)nvars()) {
            FAIL(c, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
        } else if (r < model_nx) {
            value[i] = c->x[r];
        } else if (r < vr_x0()) {
            value[i] = c->w[r - vr_input()];
        } else if (r < vr_max_step()) {
            value[i] = c->x0[r - vr_x0()];
        } else {
            value[i] = c->max_step;
        }
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(c, "fmi2SetReal: NULL array");
    for (i = 0; i < nvr; ++i) {
        const int r = (int)vr[i];
        const double v = value[i];
        if (vr[i] >= (fmi2ValueReference)nvars()) {
            FAIL(c, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
        }
        if (!isfinite(v)) {
            FAIL(c, "fmi2SetReal: value %g for value reference %u is not finite", v, (unsigned)vr[i]);
        }
        if (r < model_nx) {
            FAIL(c, "fmi2SetReal: value reference %u is an output and cannot be set", (unsigned)vr[i]);
        }
        if (r >= vr_x0() && c->state != ST_INSTANTIATED && c->state != ST_INITIALIZATION) {
            FAIL(c, "fmi2SetReal: parameter value reference %u is fixed after initialization",
                 (unsigned)vr[i]);
        }
        if (r < vr_x0()) {
            c->w[r - vr_input()] = v;
        } else if (r < vr_max_step()) {
            c->x0[r - vr_x0()] = v;
            c->x[r - vr_x0()] = v;
        } else {
            if (!(v > 0.0)) FAIL(c, "fmi2SetReal: max_step must be > 0, got %g", v);
            c->max_step = v;
        }
    }
    return fmi2OK;
}

#define NO_VARIABLES_OF_TYPE(c, function, nvr)                                              \
    do {                                                                                    \
        if (check_instance(c) != fmi2OK) return fmi2Error;                      \
        if ((nvr) > 0) FAIL((c), "%s: this FMU has no variables of that type", function);   \
        return fmi2OK;                                                                      \
    } while (0)

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2GetInteger", nvr);
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2GetBoolean", nvr);
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2GetString", nvr);
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2SetInteger", nvr);
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2SetBoolean", nvr);
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    (void)vr;
    (void)value;
    NO_VARIABLES_OF_TYPE((Instance *)comp, "fmi2SetString", nvr);
}

/* ----------------------------------------------------------------------------- unsupported */

#define UNSUPPORTED(comp, function)                                                          \
    do {                                                                                     \
        Instance *c_ = (Instance *)(comp);                                                   \
        if (check_instance(c_) != fmi2OK) return fmi2Error;                        \
        FAIL(c_, "%s is not supported by this FMU", function);                               \
    } while (0)

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED(comp, "fmi2GetFMUstate");
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED(comp, "fmi2SetFMUstate");
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED(comp, "fmi2FreeFMUstate");
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    UNSUPPORTED(comp, "fmi2SerializedFMUstateSize");
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    UNSUPPORTED(comp, "fmi2SerializeFMUstate");
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    UNSUPPORTED(comp, "fmi2DeSerializeFMUstate");
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    UNSUPPORTED(comp, "fmi2GetDirectionalDerivative");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED(comp, "fmi2SetRealInputDerivatives");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED(comp, "fmi2GetRealOutputDerivatives");
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp)
{
    UNSUPPORTED(comp, "fmi2CancelStep");
}

/* ----------------------------------------------------------------------------- stepping */

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)comp;
    const double t = currentCommunicationPoint;
    const double h = communicationStepSize;
    double ratio, dt;
    long n, k;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (c->state != ST_STEP) FAIL(c, "fmi2DoStep: not in step mode (call fmi2ExitInitializationMode first)");
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        FAIL(c, "fmi2DoStep: invalid communication point %g or step size %g", t, h);
    }
    if (fabs(t - c->time) > TIME_TOLERANCE * fmax(1.0, fabs(c->time))) {
        FAIL(c, "fmi2DoStep: communication point %.16g does not match the FMU's time %.16g", t, c->time);
    }
    ratio = ceil(h / c->max_step - 1e-9);
    if (ratio > MAX_SUBSTEPS) FAIL(c, "fmi2DoStep: step size %g needs more than 1e9 sub-steps of %g", h, c->max_step);
    n = ratio < 1.0 ? 1 : (long)ratio;
    dt = h / (double)n;
    for (k = 0; k < n; ++k) {
        rk4_substep(c, dt);
    }
    c->time = t + h;
    for (i = 0; i < model_nx; ++i) {
        if (!isfinite(c->x[i])) {
            c->state = ST_ERROR;
            FAIL(c, "fmi2DoStep: state %d became non-finite (%g) at t = %g", i, c->x[i], c->time);
        }
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(comp, "fmi2GetStatus");
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    if (check_instance(c) != fmi2OK) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = c->time;
        return fmi2OK;
    }
    FAIL(c, "fmi2GetRealStatus: unsupported status kind %d", (int)s);
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(comp, "fmi2GetIntegerStatus");
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(comp, "fmi2GetBooleanStatus");
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(comp, "fmi2GetStringStatus");
}
