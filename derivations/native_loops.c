/* ---- Hand-written assembly loops (derivations/native_loops.c) ---------------------------
 *
 * Only bookkeeping lives here: gather the coordinates of an edge or a triangle, call the
 * generated kernel above, and add its output to the robots. Every formula is in the kernels.
 * Arrays are C-contiguous; indices are 0-based int64.
 *
 * The kernels run in loops without dependencies, vectorised with `omp simd` (and the C
 * library's vector exp and expm1 where it has them), in one of two layouts:
 *   control_flat          one large formation (or a few): every edge and triangle in one list,
 *                         then each robot sums its terms;
 *   control_across_batch  many small formations (Monte Carlo batches): one loop over the
 *                         batch per edge and triangle (measured 2x faster for 1000 rhombi).
 * The proximity barrier between non-neighbours (add_proximity) is one flat list of pairs.
 */

/* On x86-64 with GCC, also compile an AVX2 version, picked at load time on CPUs that have it. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define FORMATION_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define FORMATION_CLONES
#endif

/* Batches at least this large are vectorised across formations (control_across_batch). */
#define FORMATION_ACROSS_BATCH 16

/* Grow-only scratch memory of this thread, kept between calls: a fresh allocation per call
 * is page-faulted in again every time (measured: a quarter to a third of a call's time). */
static double *scratch(size_t count)
{
    static __thread double *memory = NULL;
    static __thread size_t capacity = 0;
    if (count > capacity) {
        double *grown = realloc(memory, sizeof(double) * count);
        if (!grown) return NULL;
        memory = grown;
        capacity = count;
    }
    return memory;
}

/* One formation, or a few: every edge and triangle of the batch in one flat list.
 *
 * The sums are gathered, not scattered: robot r adds the forces listed in its incidence rows
 * edge_start[r] .. edge_start[r+1] of edge_terms (edge e on robot r as 2 e, on its partner as
 * 2 e + 1, which carries the minus sign) and tri_start[r] .. of tri_terms (3 t + vertex).
 * Every robot's sum is then a chain of register additions, not of stores to shared memory.
 */
FORMATION_CLONES
static int control_flat(int64_t batch, int64_t n_robots, const double *positions,
                      int64_t n_edges, const int64_t *edges, const double *k, const double *alpha,
                      double delta, int32_t linear, double edge_weight, const int64_t *edge_start,
                      const int64_t *edge_terms, int64_t n_triplets, const int64_t *triplets,
                      const double *k_t, const double *s_star, double triplet_weight,
                      const int64_t *tri_start, const int64_t *tri_terms, double *velocities)
{
    const int64_t ne = batch * n_edges, nt = batch * n_triplets, stride = 2 * n_robots;
    double *edge_in = scratch((size_t)(6 * ne + 14 * nt));
    if (!edge_in) return -1;
    double *edge_out = edge_in + 4 * ne + 8 * nt;
    double *dx = edge_in, *dy = dx + ne, *ke = dy + ne, *ae = ke + ne, *tri_in = ae + ne;
    double *fx = edge_out, *fy = fx + ne, *tri_out = fy + ne;
    for (int64_t b = 0, q = 0; b < batch; ++b) { /* gather the edge vectors */
        const double *p = positions + stride * b;
        for (int64_t e = 0; e < n_edges; ++e, ++q) {
            const int64_t i = edges[2 * e], j = edges[2 * e + 1];
            dx[q] = p[2 * i] - p[2 * j];
            dy[q] = p[2 * i + 1] - p[2 * j + 1];
            ke[q] = k[e];
            ae[q] = alpha[e];
        }
    }
    if (linear) {
#pragma omp simd
        for (int64_t q = 0; q < ne; ++q)
            edge_force_linear(dx[q], dy[q], ke[q], delta, ae[q], &fx[q], &fy[q]);
    } else {
#pragma omp simd
        for (int64_t q = 0; q < ne; ++q)
            edge_force_quadratic(dx[q], dy[q], ke[q], delta, ae[q], &fx[q], &fy[q]);
    }
    double *tv[8], *tf[6];
    for (int c = 0; c < 8; ++c) tv[c] = tri_in + c * nt;
    for (int c = 0; c < 6; ++c) tf[c] = tri_out + c * nt;
    for (int64_t b = 0, q = 0; b < batch; ++b) { /* gather the triangle vertices */
        const double *p = positions + stride * b;
        for (int64_t t = 0; t < n_triplets; ++t, ++q) {
            for (int c = 0; c < 3; ++c) {
                tv[2 * c][q] = p[2 * triplets[3 * t + c]];
                tv[2 * c + 1][q] = p[2 * triplets[3 * t + c] + 1];
            }
            tv[6][q] = k_t[t];
            tv[7][q] = s_star[t];
        }
    }
#pragma omp simd
    for (int64_t q = 0; q < nt; ++q)
        eq16_triplet_forces(tv[0][q], tv[1][q], tv[2][q], tv[3][q], tv[4][q], tv[5][q], tv[6][q],
                            tv[7][q], &tf[0][q], &tf[1][q], &tf[2][q], &tf[3][q], &tf[4][q],
                            &tf[5][q]);
    for (int64_t b = 0; b < batch; ++b) { /* each robot gathers its terms */
        const double *bfx = fx + b * n_edges, *bfy = fy + b * n_edges;
        for (int64_t r = 0; r < n_robots; ++r) {
            double ux = 0.0, uy = 0.0, tx = 0.0, ty = 0.0;
            for (int64_t s = edge_start[r]; s < edge_start[r + 1]; ++s) {
                const int64_t e = edge_terms[s] >> 1;
                const double sign = (edge_terms[s] & 1) ? -1.0 : 1.0;
                ux += sign * bfx[e];
                uy += sign * bfy[e];
            }
            for (int64_t s = tri_start[r]; s < tri_start[r + 1]; ++s) {
                const int64_t t = tri_terms[s] / 3, c = tri_terms[s] % 3;
                tx += tf[2 * c][b * n_triplets + t];
                ty += tf[2 * c + 1][b * n_triplets + t];
            }
            velocities[stride * b + 2 * r] = edge_weight * ux + triplet_weight * tx;
            velocities[stride * b + 2 * r + 1] = edge_weight * uy + triplet_weight * ty;
        }
    }
    return 0;
}

/* Many formations (a Monte Carlo batch): vectorised across the batch. Positions are turned
 * into rows x[robot][b], y[robot][b]; each edge (triangle) is then one loop over b with
 * contiguous loads and additions into the rows of its robots, and the rows are turned back.
 */
FORMATION_CLONES
static int control_across_batch(int64_t batch, int64_t n_robots, const double *positions,
                                int64_t n_edges, const int64_t *edges, const double *k,
                                const double *alpha, double delta, int32_t linear,
                                double edge_weight, int64_t n_triplets, const int64_t *triplets,
                                const double *k_t, const double *s_star, double triplet_weight,
                                double *velocities)
{
    const int64_t stride = 2 * n_robots;
    double *x = scratch((size_t)((4 * n_robots + 2) * batch));
    if (!x) return -1;
    double *y = x + n_robots * batch, *ux = y + n_robots * batch, *uy = ux + n_robots * batch;
    for (int64_t b = 0; b < batch; ++b)
        for (int64_t r = 0; r < n_robots; ++r) {
            x[r * batch + b] = positions[stride * b + 2 * r];
            y[r * batch + b] = positions[stride * b + 2 * r + 1];
        }
    memset(ux, 0, sizeof(double) * (size_t)(2 * n_robots * batch));
    for (int64_t e = 0; e < n_edges; ++e) {
        const int64_t i = edges[2 * e] * batch, j = edges[2 * e + 1] * batch;
        const double ke = k[e], ae = alpha[e];
        double *fx = ux + 2 * n_robots * batch, *fy = fx + batch; /* two spare rows */
        if (linear) {
#pragma omp simd
            for (int64_t b = 0; b < batch; ++b)
                edge_force_linear(x[i + b] - x[j + b], y[i + b] - y[j + b], ke, delta, ae,
                                  &fx[b], &fy[b]);
        } else {
#pragma omp simd
            for (int64_t b = 0; b < batch; ++b)
                edge_force_quadratic(x[i + b] - x[j + b], y[i + b] - y[j + b], ke, delta, ae,
                                     &fx[b], &fy[b]);
        }
#pragma omp simd
        for (int64_t b = 0; b < batch; ++b) {
            ux[i + b] += edge_weight * fx[b];
            uy[i + b] += edge_weight * fy[b];
            ux[j + b] -= edge_weight * fx[b];
            uy[j + b] -= edge_weight * fy[b];
        }
    }
    for (int64_t t = 0; t < n_triplets; ++t) {
        const int64_t a = triplets[3 * t] * batch, c = triplets[3 * t + 1] * batch,
                      d = triplets[3 * t + 2] * batch;
        const double kt = k_t[t], st = s_star[t];
#pragma omp simd
        for (int64_t b = 0; b < batch; ++b) {
            double f[6];
            eq16_triplet_forces(x[a + b], y[a + b], x[c + b], y[c + b], x[d + b], y[d + b], kt,
                                st, &f[0], &f[1], &f[2], &f[3], &f[4], &f[5]);
            ux[a + b] += triplet_weight * f[0];
            uy[a + b] += triplet_weight * f[1];
            ux[c + b] += triplet_weight * f[2];
            uy[c + b] += triplet_weight * f[3];
            ux[d + b] += triplet_weight * f[4];
            uy[d + b] += triplet_weight * f[5];
        }
    }
    for (int64_t b = 0; b < batch; ++b)
        for (int64_t r = 0; r < n_robots; ++r) {
            velocities[stride * b + 2 * r] = ux[r * batch + b];
            velocities[stride * b + 2 * r + 1] = uy[r * batch + b];
        }
    return 0;
}

/* Eq. 14: velocities (batch, n_robots, 2) of `batch` independent formations sharing one graph.
 *
 * positions (batch, n_robots, 2); edges (n_edges, 2) with per-edge k and alpha; triplets
 * (n_triplets, 3) with per-triplet k_t and s_star. linear != 0 selects the |l| attraction
 * (edge_force_linear), else 1/2 |l|^2 (edge_force_quadratic). The law is
 * U = edge_weight * sum edge forces + triplet_weight * sum Eq. 16 forces.
 * edge_start/edge_terms and tri_start/tri_terms list each robot's terms (see control_flat).
 * Returns 0, or -1 if scratch memory cannot be allocated.
 */
int formation_control(int64_t batch, int64_t n_robots, const double *positions,
                      int64_t n_edges, const int64_t *edges, const double *k, const double *alpha,
                      double delta, int32_t linear, double edge_weight, const int64_t *edge_start,
                      const int64_t *edge_terms, int64_t n_triplets, const int64_t *triplets,
                      const double *k_t, const double *s_star, double triplet_weight,
                      const int64_t *tri_start, const int64_t *tri_terms, double *velocities)
{
    if (batch >= FORMATION_ACROSS_BATCH)
        return control_across_batch(batch, n_robots, positions, n_edges, edges, k, alpha, delta,
                                    linear, edge_weight, n_triplets, triplets, k_t, s_star,
                                    triplet_weight, velocities);
    return control_flat(batch, n_robots, positions, n_edges, edges, k, alpha, delta, linear,
                        edge_weight, edge_start, edge_terms, n_triplets, triplets, k_t, s_star,
                        triplet_weight, tri_start, tri_terms, velocities);
}

/* The proximity barrier of derivations/proximity.py, added to `velocities`: for every
 * non-neighbour pair (i, j) of every formation closer than r_s, pair_weight x proximity_force
 * on robot i and minus that on robot j. Pairs at or beyond r_s add 0: psi, its slope and its
 * curvature vanish there (the numpy kernels mask them the same way).
 */
FORMATION_CLONES
static int add_proximity(int64_t batch, int64_t n_robots, const double *positions,
                         int64_t n_pairs, const int64_t *pairs, double k_p, double delta,
                         double alpha_p, double r_s, double pair_weight, double *velocities)
{
    const int64_t np = batch * n_pairs, stride = 2 * n_robots;
    double *dx = scratch((size_t)(4 * np));
    if (!dx) return -1;
    double *dy = dx + np, *fx = dy + np, *fy = fx + np;
    for (int64_t b = 0, q = 0; b < batch; ++b) { /* gather the pair vectors */
        const double *p = positions + stride * b;
        for (int64_t e = 0; e < n_pairs; ++e, ++q) {
            const int64_t i = pairs[2 * e], j = pairs[2 * e + 1];
            dx[q] = p[2 * i] - p[2 * j];
            dy[q] = p[2 * i + 1] - p[2 * j + 1];
        }
    }
#pragma omp simd
    for (int64_t q = 0; q < np; ++q) {
        double gx, gy;
        proximity_force(dx[q], dy[q], k_p, delta, alpha_p, r_s, &gx, &gy);
        const int inside = sqrt(dx[q] * dx[q] + dy[q] * dy[q]) < r_s;
        fx[q] = inside ? pair_weight * gx : 0.0;
        fy[q] = inside ? pair_weight * gy : 0.0;
    }
    for (int64_t b = 0, q = 0; b < batch; ++b) { /* add them to the robots */
        double *u = velocities + stride * b;
        for (int64_t e = 0; e < n_pairs; ++e, ++q) {
            const int64_t i = pairs[2 * e], j = pairs[2 * e + 1];
            u[2 * i] += fx[q];
            u[2 * i + 1] += fy[q];
            u[2 * j] -= fx[q];
            u[2 * j + 1] -= fy[q];
        }
    }
    return 0;
}

/* formation_control plus the proximity barrier between the n_pairs non-neighbour pairs
 * (n_pairs, 2) with width k_p, gain alpha_p and sensing radius r_s, weighted pair_weight
 * (the law's edge weight). The other arguments are formation_control's. Returns 0, or -1 if
 * scratch memory cannot be allocated.
 */
int formation_control_proximity(int64_t batch, int64_t n_robots, const double *positions,
                                int64_t n_edges, const int64_t *edges, const double *k,
                                const double *alpha, double delta, int32_t linear,
                                double edge_weight, const int64_t *edge_start,
                                const int64_t *edge_terms, int64_t n_triplets,
                                const int64_t *triplets, const double *k_t, const double *s_star,
                                double triplet_weight, const int64_t *tri_start,
                                const int64_t *tri_terms, int64_t n_pairs, const int64_t *pairs,
                                double k_p, double alpha_p, double r_s, double pair_weight,
                                double *velocities)
{
    if (formation_control(batch, n_robots, positions, n_edges, edges, k, alpha, delta, linear,
                          edge_weight, edge_start, edge_terms, n_triplets, triplets, k_t, s_star,
                          triplet_weight, tri_start, tri_terms, velocities) != 0)
        return -1;
    return add_proximity(batch, n_robots, positions, n_pairs, pairs, k_p, delta, alpha_p, r_s,
                         pair_weight, velocities);
}
