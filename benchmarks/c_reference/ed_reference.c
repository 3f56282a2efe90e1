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
 * Algorithm: the usual one-event-per-particle scheme (cell list, crossings, tournament tree).
 *  - Cells: nc x nc square cells of side w = L / nc >= 2R (nc >= 3), the most cells in which at
 *    most CAP = 4 disks fit (Oler's bound on points at mutual distance >= 2R in a w x w square).
 *    Each cell is a singly linked list: head[c] (4 bytes a cell, the smallest cell array) and
 *    the disks' nxt; a crossing unlinks the disk (from the head in most cases) and pushes it onto
 *    its new cell.  Positions stay in [0, L) (wrapped at cell crossings); neighbours across the
 *    box edge are seen through an image shift of +-L.
 *  - Disks are not reordered.  A disk is one 64-byte record: its velocity, its position
 *    extrapolated back to time 0 of the current epoch (x(t) = x0 + v t: no per-disk clock, a
 *    free flight costs nothing), its collision candidate, its event, its counter, its cell and
 *    its successor in the cell's list.  The epoch's time 0 moves forward every EPOCH units of
 *    time (O(N)), so that x0 stays small.
 *  - Each disk holds exactly one predicted event: the earliest of its cell crossing and its
 *    collision candidate (the earliest approaching pair in the 3 x 3 cells around it).  The scan
 *    first copies the cells' disks into one short list: each cell's head is stored
 *    unconditionally and the length advanced if it is a disk, its successor is read through a
 *    sentinel disk D[n] for an empty cell (the only branch is on a second disk in a cell,
 *    rare).  Then one loop predicts the pairs without branches: the disk itself is in the list
 *    and rejected (b = 0); a pair that is not approaching or has no real root gets c = +inf (a
 *    two-entry table indexed by the test); candidates are compared by cross-multiplication,
 *    c1 d2 < c2 d1 for t = c / d, so that a scan has one division.  Away from the box edge (all 9
 *    cells inside) the scan has no image shifts; at the edge each list entry carries the disk's
 *    position minus its cell's shift.
 *  - The crossing time: the wall ahead from (cell + (v > 0)) w, the direction's event code by
 *    integer arithmetic, the earlier of x and y by a select (no branches on the signs).
 *  - A collision prediction stores the partner's event counter; a popped collision whose
 *    partner has changed velocity since (counter differs) is stale: the disk is predicted again.
 *  - After a cell crossing only the 3 cells that became adjacent are scanned, if the stored
 *    candidate is still valid (or there is none): pairs with the old neighbours are predicted.
 *  - Event queue: a tournament tree over the N disks in the implicit layout of 2N nodes (leaf
 *    N + i for disk i, node k < N the earlier of 2k and 2k + 1; no padding to a power of two).
 *    Nodes hold (time, disk), so the next event is node 1 and an update walks one leaf-to-root
 *    path with conditional moves, reading only the siblings' nodes (no indirection to times).
 *  - Collision times: t = c / (sqrt(b^2 - a c) - b) (a = |v|^2, b = r.v < 0, c = r^2 - s^2), the
 *    stable root; overlapping approaching pairs (c < 0) collide at once.
 *  - The code is written so that the compiler (GCC at -O3) emits selects, not branches, where
 *    the outcome is unpredictable (hence sqrt(fabs(disc)), the reject table, arithmetic
 *    selects, ternaries rather than fmin/fmax, which without -ffast-math are library calls).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define CAP 4           /* the most disks in a cell (its side is chosen so that no more fit) */
#define EPOCH 4.0       /* length of an epoch (time units) */

/* a disk, one cache line: what its prediction reads and writes, and what a neighbour's scan reads */
typedef struct {
    double x, y, vx, vy; /* position at time 0 of the epoch, velocity */
    double ct;           /* collision candidate: time, */
    int cand, ccnt;      /* partner (or -1) and the partner's counter at prediction */
    int code;            /* the event: >= 0 partner, -1/-2 cross x+/x-, -3/-4 cross y+/y- */
    int cnt;             /* incremented at every velocity change */
    int nxt;             /* the next disk of the cell's list, or -1 */
    int16_t cx, cy;      /* the disk's cell */
} __attribute__((aligned(64))) disk;
typedef struct { double t; int64_t i; } node;

static int n, nc;
static double L, sig2, w;
static disk *restrict D;
static int *restrict head;   /* nc^2: the first disk of each cell's list, or -1 */
static node *restrict tr;    /* 2 n nodes: leaf n + i is disk i, node k < n the earlier of 2k, 2k + 1 */
static double base;          /* absolute time of the epoch's time 0 */
static long long ncoll, nevents;
static const double reject[2] = {INFINITY, 0.0}; /* added to c: a rejected pair, a root */

static double kinetic(void) {
    double e = 0.0;
    for (int i = 0; i < n; i++) e += 0.5 * (D[i].vx * D[i].vx + D[i].vy * D[i].vy);
    return e;
}

static inline int cell_of(double x) {
    int c = (int)floor(x / w);
    return c < 0 ? 0 : (c >= nc ? nc - 1 : c);
}

static inline void cell_add(int i) {
    int *h = head + D[i].cy * nc + D[i].cx;
    D[i].nxt = *h;
    *h = i;
}

static inline void cell_remove(int i) {
    int *p = head + D[i].cy * nc + D[i].cx;
    while (*p != i) p = &D[*p].nxt;
    *p = D[i].nxt;
}

/* append the disks of the cell list starting at j to lst[m..]: the first without a branch on
 * whether there is one (D[n] is a sentinel with nxt = -1); returns the new length */
static inline int append(int *lst, int m, int j) {
    lst[m] = j;
    m += j >= 0;
    for (int k = D[j < 0 ? n : j].nxt; __builtin_expect(k >= 0, 0); k = D[k].nxt) {
        if (m == 9 * CAP) { fprintf(stderr, "cell overflow (overlapping disks?)\n"); exit(1); }
        lst[m++] = k;
    }
    return m;
}

/* leaf i now holds event time t: replay its path to the root, the winner carried in registers */
static inline void tree_update(int i, double t) {
    int p = n + i;
    double tw = t;
    int64_t win = i;
    tr[p].t = t;
    for (; p > 1; p >>= 1) {
        double ts = tr[p ^ 1].t;
        int64_t s = tr[p ^ 1].i;
        int lt = ts < tw;
        win = lt ? s : win;
        tw = lt ? ts : tw;
        tr[p >> 1].t = tw;
        tr[p >> 1].i = win;
    }
}

static void tree_build(void) {
    for (int k = n - 1; k >= 1; k--) tr[k] = tr[2 * k].t <= tr[2 * k + 1].t ? tr[2 * k] : tr[2 * k + 1];
}

/* the pair predictions of disk a (at xi, yi at time tnow) with the m disks of lst (through the
 * image shifts folded into sx, sy, or none if NULL), branch-free: approaching, a real root,
 * earlier than the best so far (*tb from now, partner *best) */
static inline void pairs(const disk *a, double xi, double yi, double tnow, const int *lst, int m,
                         const double *sx, const double *sy, double *tb_, int *best_) {
    double cb = *tb_ < INFINITY ? *tb_ : 1.0, db = *tb_ < INFINITY ? 1.0 : 0.0; /* tb = cb / db */
    int best = *best_;
    for (int k = 0; k < m; k++) {
        int j = lst[k];
        const disk *b = &D[j];
        double rx = (sx ? sx[k] : xi) - (b->x + b->vx * tnow);
        double ry = (sy ? sy[k] : yi) - (b->y + b->vy * tnow);
        double ux = a->vx - b->vx, uy = a->vy - b->vy;
        double bb = rx * ux + ry * uy;
        double cc = rx * rx + ry * ry - sig2;
        double aa = ux * ux + uy * uy;
        double disc = bb * bb - aa * cc;
        double den = sqrt(fabs(disc)) - bb;
        cc += reject[(bb < 0.0) & (disc >= 0.0)]; /* +inf unless approaching with a real root */
        int lt = cc * db < cb * den;              /* cc / den < cb / db, both denominators > 0 */
        best = lt ? j : best;
        cb = lt ? cc : cb;
        db = lt ? den : db;
    }
    *tb_ = cb / db;
    *best_ = best;
}

/* Predict disk i at time tnow (of the epoch). mode: 0 full 3x3 scan; a crossing code -1..-4: the
 * 3 newly adjacent cells only, keeping the stored candidate if it is still valid. Returns the
 * event's time; the tree is the caller's. */
static inline double predict(int i, double tnow, int mode) {
    const disk a = D[i]; /* a copy: the fields used below are not written before the end */
    disk *bi = &D[i];
    double xi = a.x + a.vx * tnow, yi = a.y + a.vy * tnow;
    int ci = a.cx, cj = a.cy;

    /* cell crossing (integer arithmetic and selects, no branches on the signs of the velocity) */
    int pxp = a.vx > 0.0, pyp = a.vy > 0.0;
    double tx = ((ci + pxp) * w - xi) / a.vx;
    double ty = ((cj + pyp) * w - yi) / a.vy;
    tx = a.vx == 0.0 ? INFINITY : tx;
    ty = a.vy == 0.0 ? INFINITY : ty;
    int xfirst = tx <= ty;
    double tcross = tx < ty ? tx : ty;
    tcross = tcross > 0.0 ? tcross : 0.0;
    int ccross = -4 + pyp + xfirst * (2 + pxp - pyp); /* -1/-2 x+/x-, -3/-4 y+/y- */

    /* the disks of the cells to scan */
    int xlo = -1, xhi = 1, ylo = -1, yhi = 1;
    double tb = INFINITY; /* best collision time from now */
    int best = -1;
    if (mode != 0) {
        int o = bi->cand;
        if (o < 0 || bi->ccnt == D[o].cnt) {
            if (o >= 0) { tb = bi->ct - tnow; best = o; }
            if (mode == -1) xlo = 1;
            else if (mode == -2) xhi = -1;
            else if (mode == -3) ylo = 1;
            else yhi = -1;
        }
    }
    int lst[9 * CAP + 1];
    int m = 0;
    if (__builtin_expect(ci > 0 && ci < nc - 1 && cj > 0 && cj < nc - 1, 1)) {
        /* away from the box edge: no image shifts */
        for (int dy = ylo; dy <= yhi; dy++) {
            const int *row = head + (cj + dy) * nc + ci;
            for (int dx = xlo; dx <= xhi; dx++) m = append(lst, m, row[dx]);
        }
        pairs(&a, xi, yi, tnow, lst, m, NULL, NULL, &tb, &best);
    } else {
        double shx[10 * CAP], shy[10 * CAP]; /* the disk's position minus the neighbour's shift */
        for (int dy = ylo; dy <= yhi; dy++) {
            int ny = cj + dy;
            double sy = 0.0;
            if (ny < 0) { ny += nc; sy = -L; }
            else if (ny >= nc) { ny -= nc; sy = L; }
            for (int dx = xlo; dx <= xhi; dx++) {
                int nx = ci + dx;
                double sx = 0.0;
                if (nx < 0) { nx += nc; sx = -L; }
                else if (nx >= nc) { nx -= nc; sx = L; }
                int m0 = m;
                m = append(lst, m, head[ny * nc + nx]);
                /* CAP entries unconditionally; the second loop only runs for a cell holding more
                 * than CAP disks, which overlapping disks alone could make */
                for (int k = m0; k < m0 + CAP; k++) { shx[k] = xi - sx; shy[k] = yi - sy; }
                for (int k = m0 + CAP; k < m; k++) { shx[k] = xi - sx; shy[k] = yi - sy; }
            }
        }
        pairs(&a, xi, yi, tnow, lst, m, shx, shy, &tb, &best);
    }
    double tc = tb < 0.0 ? 0.0 : tb;
    bi->cand = best;
    bi->ct = tnow + tc;
    if (best >= 0) bi->ccnt = D[best].cnt;
    int win = tc < tcross;
    bi->code = ccross + win * (best - ccross); /* win ? best : ccross, without a branch */
    return tnow + (tc < tcross ? tc : tcross);
}

static void collide(int i, int j, double t) {
    disk *a = &D[i], *b = &D[j];
    double rx = (a->x + a->vx * t) - (b->x + b->vx * t);
    double ry = (a->y + a->vy * t) - (b->y + b->vy * t);
    if (rx > 0.5 * L) rx -= L; else if (rx < -0.5 * L) rx += L;
    if (ry > 0.5 * L) ry -= L; else if (ry < -0.5 * L) ry += L;
    double f = ((a->vx - b->vx) * rx + (a->vy - b->vy) * ry) / (rx * rx + ry * ry); /* unit masses */
    double fx = f * rx, fy = f * ry;
    a->vx -= fx; a->vy -= fy;
    b->vx += fx; b->vy += fy;
    a->x += fx * t; a->y += fy * t; /* the same position at t with the new velocity */
    b->x -= fx * t; b->y -= fy * t;
    D[i].cnt++;
    D[j].cnt++;
}

/* the cell steps of the crossing codes -1..-4 (x+, x-, y+, y-) */
static const int step_x[4] = {1, -1, 0, 0}, step_y[4] = {0, 0, 1, -1};

static inline void cross(int i, int code) {
    cell_remove(i);
    disk *c = &D[i];
    int x = c->cx + step_x[-1 - code], y = c->cy + step_y[-1 - code];
    int wx = (x == nc) - (x < 0), wy = (y == nc) - (y < 0); /* through the box edge: +-1 */
    c->cx = x - wx * nc;
    c->cy = y - wy * nc;
    c->x -= wx * L;
    c->y -= wy * L;
    cell_add(i);
}

/* move time 0 of the epoch to tnow */
static void rebase(double tnow) {
    for (int i = 0; i < n; i++) {
        D[i].x += D[i].vx * tnow;
        D[i].y += D[i].vy * tnow;
        D[i].ct -= tnow;
    }
    for (int k = 1; k < 2 * n; k++) tr[k].t -= tnow;
    base += tnow;
}

/* process events until absolute time t_stop or collision count c_stop; returns the clock */
static double run(double tnow, double t_stop, long long c_stop) {
    double stop = t_stop - base;
    while (ncoll < c_stop) {
        double t = tr[1].t;
        int i = (int)tr[1].i;
        if (t > stop) break;
        if (t > tnow) tnow = t;
        if (__builtin_expect(tnow > EPOCH, 0)) {
            rebase(tnow);
            stop = t_stop - base;
            tnow = 0.0;
        }
        int code = D[i].code;
        if (code >= 0) {
            if (D[i].ccnt != D[code].cnt) { tree_update(i, predict(i, tnow, 0)); continue; } /* stale */
            collide(i, code, tnow);
            ncoll++;
            nevents++;
            tree_update(i, predict(i, tnow, 0));
            tree_update(code, predict(code, tnow, 0));
        } else {
            cross(i, code);
            nevents++;
            tree_update(i, predict(i, tnow, code));
        }
    }
    return tnow;
}

static void *xmalloc(size_t s) {
    void *p = aligned_alloc(64, (s + 63) / 64 * 64);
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
    double sig = 2.0 * R;
    sig2 = sig * sig;
    /* the most cells of side >= sig whose capacity bound (Oler: at most 2/sqrt(3) (w/s)^2 +
     * 2 w/s + 1 points at mutual distances >= s in a w x w square) is at most CAP */
    for (nc = (int)floor(L / sig); nc >= 3; nc--) {
        double u = L / nc / sig;
        if (floor(2.0 / sqrt(3.0) * u * u + 2.0 * u + 1.0 + 1e-9) <= CAP) break;
    }
    if (nc < 3) { fprintf(stderr, "box too small for 3 cells a side\n"); return 1; }
    if (nc > INT16_MAX) { fprintf(stderr, "too many cells a side\n"); return 1; }
    w = L / nc;

    D = xmalloc(sizeof(disk) * (n + 1));
    head = xmalloc(sizeof(int) * nc * nc);
    tr = xmalloc(sizeof(node) * 2 * n);
    double *buf = xmalloc(sizeof(double) * 4 * n);
    if (fread(buf, 8, 4 * (size_t)n, f) != 4 * (size_t)n) { fprintf(stderr, "short file\n"); return 1; }
    fclose(f);
    for (int i = 0; i < n; i++) {
        D[i].x = buf[2 * i];
        D[i].y = buf[2 * i + 1];
        D[i].vx = buf[2 * n + 2 * i];
        D[i].vy = buf[2 * n + 2 * i + 1];
        D[i].cnt = 0;
        D[i].cand = -1;
    }
    free(buf);
    for (int c = 0; c < nc * nc; c++) head[c] = -1;
    D[n].nxt = -1;
    for (int i = 0; i < n; i++) {
        D[i].cx = cell_of(D[i].x);
        D[i].cy = cell_of(D[i].y);
        cell_add(i);
    }
    for (int q = 0; q < n; q++) {
        tr[n + q].t = predict(q, 0.0, 0);
        tr[n + q].i = q;
    }
    tree_build();

    double tnow = run(0.0, warm, 1LL << 62);
    double ke0 = kinetic(), t0 = base + tnow;
    long long c0 = ncoll, e0 = nevents;
    clock_t k0 = clock();
    tnow = run(tnow, INFINITY, ncoll + want);
    clock_t k1 = clock();
    double ke1 = kinetic();
    long long dc = ncoll - c0;
    double span = base + tnow - t0;
    printf("collisions %lld events %lld cpu_seconds %.6f sim_time %.17g ke_start %.17g ke_end %.17g "
           "rate %.10g\n", dc, nevents - e0, (double)(k1 - k0) / CLOCKS_PER_SEC, span, ke0, ke1,
           2.0 * (double)dc / ((double)n * span));
    return 0;
}
