/* Event-driven molecular dynamics of elastic hard disks in a periodic square box: a plain C
 * reference loop for the speed of granxr's event-driven engine (benchmarks/vs_c.py).
 *
 *     cc -O3 -march=native -o ed_reference ed_reference.c -lm
 *     ed_reference STATE WARMUP_TIME COLLISIONS
 *
 * STATE is a binary file, native byte order: int64 N, float64 L, float64 R (every disk's radius),
 * then N x (x, y) positions in [0, L) and N x (vx, vy) velocities, float64 (unit masses).
 * The program runs until time WARMUP_TIME, then COLLISIONS more pair collisions, and prints one
 * line of `key value` pairs: collisions, events, cpu_seconds (clock(), the measured part only),
 * sim_time, ke_start and ke_end (kinetic energy at the start and the end of the measured part),
 * rate (pair collisions per particle per unit time over the measured part: 2 C / (N t)).
 *
 * Algorithm: the usual one-event-per-particle scheme.
 *  - Cells: nc x nc square cells of side w = L / nc >= 2R (nc >= 3), doubly linked lists of the
 *    disks in each cell; positions stay in [0, L) (wrapped at cell crossings), neighbours across
 *    the box edge are seen through an image shift of +-L.
 *  - Each disk keeps its own clock t (free flight is lazy: the position is that at time t).
 *  - Each disk holds exactly one predicted event: the earliest of its cell crossing and its
 *    collision candidate (the earliest approaching pair in the 3 x 3 cells around it).
 *  - A collision prediction stores the partner's event counter; a popped collision whose
 *    partner has changed velocity since (counter differs) is stale: the disk is predicted again.
 *  - After a cell crossing only the 3 cells that became adjacent are scanned, if the stored
 *    candidate is still valid (or there is none): pairs with the old neighbours are predicted.
 *  - Event queue: a tournament tree (complete binary tree over P >= N leaves, each inner node
 *    holding the disk with the earlier event of its two children): the next event is tree[1],
 *    an update walks one leaf-to-root path with conditional moves.
 *  - Collision times: t = c / (sqrt(b^2 - a c) - b) (a = |v|^2, b = r.v < 0, c = r^2 - s^2), the
 *    stable root; overlapping approaching pairs (c < 0) collide at once.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

/* the hot record of a disk, one cache line: what the neighbour scan reads */
typedef struct {
    double x, y, vx, vy, t; /* position at the disk's own clock t, velocity */
    int nxt, prv;           /* doubly linked list of the disk's cell */
    int cnt;                /* incremented at every velocity change */
    int pad;
} __attribute__((aligned(64))) disk;

static int n, nc, P;
static double L, sig, sig2, w;
static disk *d;
static double *ev_t;         /* (n + 1) predicted event time; ev_t[n] = inf (empty leaves) */
static double *cand_t;       /* time of the collision candidate */
static int *ev_code;         /* >= 0 partner, -1/-2 cross x+/x-, -3/-4 cross y+/y- */
static int *cand;            /* partner of the collision candidate, or -1 */
static int *cand_cnt;        /* the partner's counter at prediction */
static int *cx, *cy, *head;
static int *tree;            /* (2P) tournament tree of disk indices */
static long long ncoll, nevents;

static double kinetic(void) {
    double e = 0.0;
    for (int i = 0; i < n; i++) e += 0.5 * (d[i].vx * d[i].vx + d[i].vy * d[i].vy);
    return e;
}

static inline int cell_of(double x) {
    int c = (int)floor(x / w);
    return c < 0 ? 0 : (c >= nc ? nc - 1 : c);
}

static inline void link_cell(int i) {
    int c = cy[i] * nc + cx[i];
    int h = head[c];
    d[i].nxt = h;
    d[i].prv = -1;
    if (h >= 0) d[h].prv = i;
    head[c] = i;
}

static inline void unlink_cell(int i) {
    int p = d[i].prv, q = d[i].nxt;
    if (p >= 0) d[p].nxt = q;
    else head[cy[i] * nc + cx[i]] = q;
    if (q >= 0) d[q].prv = p;
}

/* leaf i changed: replay its path to the root, the winner carried in registers */
static inline void tree_update(int i) {
    int win = i;
    double tw = ev_t[i];
    for (int p = P + i; p > 1; p >>= 1) {
        int s = tree[p ^ 1];
        double ts = ev_t[s];
        int lt = ts < tw;
        win = lt ? s : win;
        tw = lt ? ts : tw;
        tree[p >> 1] = win;
    }
}

static void tree_build(void) {
    for (int q = 0; q < P; q++) tree[P + q] = q < n ? q : n;
    for (int k = P - 1; k >= 1; k--) {
        int a = tree[2 * k], b = tree[2 * k + 1];
        tree[k] = ev_t[a] <= ev_t[b] ? a : b;
    }
}

/* Predict disk i (synchronised to tnow first). mode: 0 full 3x3 scan; a crossing code -1..-4:
 * the 3 newly adjacent cells only, keeping the stored candidate if it is still valid. */
static void predict(int i, double tnow, int mode, int update) {
    disk *a = &d[i];
    double dt0 = tnow - a->t;
    double xi = a->x + a->vx * dt0, yi = a->y + a->vy * dt0;
    a->x = xi;
    a->y = yi;
    a->t = tnow;
    double vxi = a->vx, vyi = a->vy;
    int ci = cx[i], cj = cy[i];

    /* cell crossing (selects, no branches on the signs of the velocity) */
    int pxp = vxi > 0.0, pyp = vyi > 0.0;
    double tx = ((pxp ? ci + 1 : ci) * w - xi) / vxi;
    double ty = ((pyp ? cj + 1 : cj) * w - yi) / vyi;
    tx = vxi == 0.0 ? INFINITY : tx;
    ty = vyi == 0.0 ? INFINITY : ty;
    int xfirst = tx <= ty;
    double tcross = xfirst ? tx : ty;
    int ccross = xfirst ? (pxp ? -1 : -2) : (pyp ? -3 : -4);
    tcross = tcross < 0.0 ? 0.0 : tcross;

    /* collision candidate */
    int xlo = -1, xhi = 1, ylo = -1, yhi = 1;
    double tb = INFINITY; /* best collision time from now */
    int best = -1;
    if (mode != 0) {
        int o = cand[i];
        if (o < 0 || cand_cnt[i] == d[o].cnt) {
            if (o >= 0) { tb = cand_t[i] - tnow; best = o; }
            if (mode == -1) xlo = 1;
            else if (mode == -2) xhi = -1;
            else if (mode == -3) ylo = 1;
            else yhi = -1;
        }
    }
    for (int dy = ylo; dy <= yhi; dy++) {
        int ny = cj + dy;
        double shy = 0.0;
        if (ny < 0) { ny += nc; shy = -L; }
        else if (ny >= nc) { ny -= nc; shy = L; }
        for (int dx = xlo; dx <= xhi; dx++) {
            int nx = ci + dx;
            double shx = 0.0;
            if (nx < 0) { nx += nc; shx = -L; }
            else if (nx >= nc) { nx -= nc; shx = L; }
            for (int j = head[ny * nc + nx]; j >= 0; j = d[j].nxt) {
                if (j == i) continue;
                const disk *b = &d[j];
                double dtj = tnow - b->t;
                double rx = xi - (b->x + b->vx * dtj + shx);
                double ry = yi - (b->y + b->vy * dtj + shy);
                double ux = vxi - b->vx, uy = vyi - b->vy;
                double bb = rx * ux + ry * uy;
                double cc = rx * rx + ry * ry - sig2;
                double aa = ux * ux + uy * uy;
                double disc = bb * bb - aa * cc;
                double t = cc / (sqrt(disc > 0.0 ? disc : 0.0) - bb);
                /* branch-free: approaching, a real root, earlier than the best so far */
                int ok = (bb < 0.0) & (disc >= 0.0) & (t < tb);
                tb = ok ? t : tb;
                best = ok ? j : best;
            }
        }
    }
    double tc = tb;
    if (tc < 0.0) tc = 0.0;
    cand[i] = best;
    cand_t[i] = tnow + tc;
    if (best >= 0) cand_cnt[i] = d[best].cnt;
    if (tc < tcross) { ev_t[i] = tnow + tc; ev_code[i] = best; }
    else { ev_t[i] = tnow + tcross; ev_code[i] = ccross; }
    if (update) tree_update(i);
}

static inline void advance(int i, double tnow) {
    double dt = tnow - d[i].t;
    d[i].x += d[i].vx * dt;
    d[i].y += d[i].vy * dt;
    d[i].t = tnow;
}

static void collide(int i, int j, double tnow) {
    advance(i, tnow);
    advance(j, tnow);
    double rx = d[i].x - d[j].x, ry = d[i].y - d[j].y;
    if (rx > 0.5 * L) rx -= L; else if (rx < -0.5 * L) rx += L;
    if (ry > 0.5 * L) ry -= L; else if (ry < -0.5 * L) ry += L;
    double r2 = rx * rx + ry * ry;
    double f = ((d[i].vx - d[j].vx) * rx + (d[i].vy - d[j].vy) * ry) / r2; /* equal unit masses */
    d[i].vx -= f * rx;
    d[i].vy -= f * ry;
    d[j].vx += f * rx;
    d[j].vy += f * ry;
    d[i].cnt++;
    d[j].cnt++;
}

static void cross(int i, int code, double tnow) {
    advance(i, tnow);
    unlink_cell(i);
    switch (code) {
    case -1: if (++cx[i] == nc) { cx[i] = 0; d[i].x -= L; } break;
    case -2: if (--cx[i] < 0) { cx[i] = nc - 1; d[i].x += L; } break;
    case -3: if (++cy[i] == nc) { cy[i] = 0; d[i].y -= L; } break;
    default: if (--cy[i] < 0) { cy[i] = nc - 1; d[i].y += L; } break;
    }
    link_cell(i);
}

/* process events until time t_stop or collision count c_stop; returns the clock */
static double run(double tnow, double t_stop, long long c_stop) {
    while (ncoll < c_stop) {
        int i = tree[1];
        double t = ev_t[i];
        if (t > t_stop) break;
        if (t > tnow) tnow = t;
        int code = ev_code[i];
        if (code >= 0) {
            if (cand_cnt[i] != d[code].cnt) { predict(i, tnow, 0, 1); continue; } /* stale */
            collide(i, code, tnow);
            ncoll++;
            nevents++;
            predict(i, tnow, 0, 1);
            predict(code, tnow, 0, 1);
        } else {
            cross(i, code, tnow);
            nevents++;
            predict(i, tnow, code, 1);
        }
    }
    return tnow;
}

static void *xmalloc(size_t s) {
    void *p = malloc(s);
    if (!p) { fprintf(stderr, "out of memory\n"); exit(1); }
    return p;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s STATE WARMUP_TIME COLLISIONS\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) { perror(argv[1]); return 1; }
    int64_t n64;
    double R;
    if (fread(&n64, 8, 1, f) != 1 || fread(&L, 8, 1, f) != 1 || fread(&R, 8, 1, f) != 1) {
        fprintf(stderr, "bad header\n");
        return 1;
    }
    n = (int)n64;
    double warm = atof(argv[2]);
    long long want = atoll(argv[3]);
    sig = 2.0 * R;
    sig2 = sig * sig;
    nc = (int)floor(L / sig);
    if (nc < 3) { fprintf(stderr, "box too small for 3 cells a side\n"); return 1; }
    w = L / nc;
    for (P = 2; P < n; P *= 2) {}

    d = aligned_alloc(64, sizeof(disk) * n);
    if (!d) { fprintf(stderr, "out of memory\n"); return 1; }
    ev_t = xmalloc(sizeof(double) * (n + 1));
    cand_t = xmalloc(sizeof(double) * n);
    ev_code = xmalloc(sizeof(int) * n);
    cand = xmalloc(sizeof(int) * n);
    cand_cnt = xmalloc(sizeof(int) * n);
        cx = xmalloc(sizeof(int) * n);
    cy = xmalloc(sizeof(int) * n);
    head = xmalloc(sizeof(int) * nc * nc);
    tree = xmalloc(sizeof(int) * 2 * P);
    double *buf = xmalloc(sizeof(double) * 4 * n);
    if (fread(buf, 8, 4 * (size_t)n, f) != 4 * (size_t)n) { fprintf(stderr, "short file\n"); return 1; }
    fclose(f);
    for (int i = 0; i < n; i++) {
        d[i].x = buf[2 * i];
        d[i].y = buf[2 * i + 1];
        d[i].vx = buf[2 * n + 2 * i];
        d[i].vy = buf[2 * n + 2 * i + 1];
        d[i].t = 0.0;
        d[i].cnt = 0;
    }
    free(buf);
    for (int c = 0; c < nc * nc; c++) head[c] = -1;
    for (int i = 0; i < n; i++) {
        cx[i] = cell_of(d[i].x);
        cy[i] = cell_of(d[i].y);
        link_cell(i);
    }
    ev_t[n] = INFINITY;
    for (int i = 0; i < n; i++) predict(i, 0.0, 0, 0);
    tree_build();

    double tnow = run(0.0, warm, 1LL << 62);
    for (int i = 0; i < n; i++) advance(i, tnow);
    double ke0 = kinetic(), t0 = tnow;
    long long c0 = ncoll, e0 = nevents;
    clock_t k0 = clock();
    tnow = run(tnow, INFINITY, ncoll + want);
    clock_t k1 = clock();
    for (int i = 0; i < n; i++) advance(i, tnow);
    double ke1 = kinetic();
    long long dc = ncoll - c0;
    printf("collisions %lld events %lld cpu_seconds %.6f sim_time %.17g ke_start %.17g ke_end %.17g "
           "rate %.10g\n", dc, nevents - e0, (double)(k1 - k0) / CLOCKS_PER_SEC, tnow - t0, ke0, ke1,
           2.0 * (double)dc / ((double)n * (tnow - t0)));
    return 0;
}
