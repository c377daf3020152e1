/*
 * integrator_chain.c - chain of ORDER integrators in DIM dimensions (compile with -DORDER=R -DDIM=N).
 *
 * The state is R blocks of N entries: block 1 = positions, block 2 = their derivatives, ...
 *
 *   block_b' = block_{b+1} + d_b     (b = 1 .. R-1)
 *   block_R' = u + d_R
 *
 * inputs w = [u_1..u_N, d_1..d_{R*N}] (d grouped in the same blocks as the state).
 */
#include "model.h"

#ifndef ORDER
#error "compile with -DORDER=<order of the chain>"
#endif
#ifndef DIM
#error "compile with -DDIM=<dimension>"
#endif
#if ORDER < 1 || DIM < 1
#error "ORDER and DIM must be >= 1"
#endif

#define NX (ORDER * DIM)

const int model_nx = NX;
const int model_nw = DIM + NX;

void model_derivatives(const double *x, const double *w, double *dx)
{
    const double *u = w;
    const double *d = w + DIM;
    int i;
    for (i = 0; i < NX - DIM; ++i) {
        dx[i] = x[i + DIM] + d[i];
    }
    for (i = 0; i < DIM; ++i) {
        dx[NX - DIM + i] = u[i] + d[NX - DIM + i];
    }
}
