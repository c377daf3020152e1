/*
 * model.h - the interface between the generic FMI 2.0 co-simulation wrapper (fmi2_cs.c) and one
 * model file (wmr.c, integrator_chain.c).  Written for the swarm project.
 *
 * A model is an ODE  x' = f(x, w)  with NX states and NW inputs (controls then disturbances), both
 * held constant over a communication step (zero-order hold).  The wrapper integrates it with
 * classical fixed-step RK4.
 *
 * Value references are laid out by the wrapper, identical to the generated modelDescription.xml:
 *   0 .. NX-1                  states (causality output)
 *   NX .. NX+NW-1              inputs (causality input, start 0)
 *   NX+NW .. 2*NX+NW-1         initial states x_i0 (parameter, fixed)
 *   2*NX+NW                    max_step (parameter, fixed): largest internal RK4 step
 */
#ifndef SWARM_PLANT_MODEL_H
#define SWARM_PLANT_MODEL_H

#if defined(__GNUC__)
#define MODEL_INTERNAL __attribute__((visibility("hidden")))
#else
#define MODEL_INTERNAL
#endif

/* number of states and of inputs (both > 0), defined by the model file */
extern MODEL_INTERNAL const int model_nx;
extern MODEL_INTERNAL const int model_nw;

/* dx = f(x, w); x has model_nx entries, w has model_nw entries, dx has model_nx entries */
MODEL_INTERNAL void model_derivatives(const double *x, const double *w, double *dx);

#endif
