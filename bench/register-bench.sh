#!/usr/bin/env bash
# bench/register-bench.sh — graphs/register.yaml on N synthetic scans around the temple, each
# moved by a known random motion (`rangeflow synth --move`, `--truth`), under a hard memory cap;
# then every recovered pose against the truth (relative to the identity scan), after the global
# solve and along a chain of pairwise steps from the identity scan, and every kept pair's error
# (worst first) with the best one's; when the run failed, every converged pair's error.
#
#   bench/register-bench.sh [--scans N] [--layout ring|around|uneven|facade] [--width W] [--height H]
#                           [--mode small|large] [--site temple|ruins] [--threads N]
#                           [--memory SIZE] [--cap SIZE] [--no-run] [-- extra run flags]
#
# Layouts: ring, scanners on an ellipse 26 x 15 m around the temple, the first at 180/N degrees;
# around, 8 scanners at the temple's corners (each seeing two facades) and the middle of each side
# (those of tests/registration/register_graph_test.cpp; needs --scans 8); uneven, N scanners 40°
# apart on an ellipse 27 x 15.5 m from 10°, so that none stands across the temple from another
# (the temple is the same turned by 180°, so `initial: level` cannot tell such scans apart; N <= 9);
# facade, 6 m apart along its south side (y = -15 m, from x = -21 m). Defaults: a ring of 16 scans of 1800 x 320, small
# motions (<= 1 degree about any axis through the scanner, which moves <= 0.3 m; `initial:
# given`); large: any yaw about the world's z axis, <= 5 m in x and y, level (`initial:
# level`). --site: synth's scene (default temple; ruins has no symmetry, as a real site, and is
# the one where `initial: level` can be right at all). 2 threads, --memory 1GiB under ../shared/tools/memcap --limit 1G ($MEMCAP: another
# path to it). Scans are cached in $BENCH_DIR (default /tmp/rangeflow-bench). Errors: the
# rotation angle between truth and result, and the RMS distance between where they put the
# scan's returns within 40 m (every 4th row and column, or every (width/900)th on larger scans);
# also with the gauge removed (every pose moved by the one rigid motion that best fits them all to
# the truth, as trajectory errors are usually given), so that the identity scan's own error does
# not reach the others through the lever arm; and what is left then that no loop closure can see:
# the layout's scale (ppm) and a yaw the scans share about their own centres; and, up to 32 scans
# (--ideal-scans N: up to N; 120 took 25 minutes), the ratio an ideal solve on the run's
# own graph gives (its pairs off by what their weights in registration.json claim), to the best
# pair and to the median one; how far the pairs are off against their weights (e'We, 5.35 for
# pairs off by what they claim); last the worst pose with the gauge removed over the best kept
# pair (the issue's ratio) and over the median kept pair, which does not fall as pairs are added.
# --no-run: only the errors of the last run's output.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
scans=16; layout=ring; width=1800; height=320; mode=small; site=temple; threads=2; memory=1GiB; cap=1G; extra=()
ideal_scans=32
run=1
while [ $# -gt 0 ]; do
  case "$1" in
    --scans) scans=$2; shift 2 ;;
    --layout) layout=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --mode) mode=$2; shift 2 ;;
    --site) site=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --no-run) run=0; shift ;;
    --ideal-scans) ideal_scans=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,/^set -euo pipefail/{/^set/!p}' "$0"; exit 0 ;;
    *) echo "register-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$mode" in small) initial=given ;; large) initial=level ;;
  *) echo "register-bench.sh: --mode must be small or large, got '$mode'" >&2; exit 2 ;; esac
bin=${RANGEFLOW_BIN:-$root/build/release/engine/cli/rangeflow}
if [ ! -x "$bin" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow >/dev/null)
fi
case "$layout" in ring|facade) ;;
  uneven) [ "$scans" -le 9 ] || { echo "register-bench.sh: --layout uneven has at most 9 scanners (40 degrees apart)" >&2; exit 2; } ;;
  around) [ "$scans" = 8 ] || { echo "register-bench.sh: --layout around has 8 scanners; give --scans 8" >&2; exit 2; } ;;
  *) echo "register-bench.sh: --layout must be ring, around, uneven or facade, got '$layout'" >&2; exit 2 ;; esac
case "$site" in temple) site_dir= ;; ruins) site_dir=_ruins ;;
  *) echo "register-bench.sh: --site must be temple or ruins, got '$site'" >&2; exit 2 ;; esac
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/register_${layout}_${mode}_${scans}_${width}x${height}${site_dir}
mkdir -p "$dir/scans" "$dir/truth"
# Scanner positions on an ellipse 26 x 15 m around the temple, and the motions, from a fixed seed.
python3 - "$scans" "$mode" "$layout" > "$dir/setup.txt" <<'PY'
import math, random, sys
n, mode, layout = int(sys.argv[1]), sys.argv[2], sys.argv[3]
rng = random.Random(1313)
around = [(-24, -13), (0, -15), (24, -13), (27, 0), (24, 13), (0, 15), (-24, 13), (-27, 0)]
for k in range(n):
    a = 2 * math.pi * (k + 0.5) / n
    u = math.radians(10 + 40 * k)
    x, y = (26 * math.cos(a), 15 * math.sin(a)) if layout == "ring" else \
           around[k] if layout == "around" else \
           (27 * math.cos(u), 15.5 * math.sin(u)) if layout == "uneven" else (-21 + 6 * k, -15)
    if mode == "small":
        # A pose error of the scanner: turned about its own centre s, then moved by t, so
        # --move's translation is s + t - R s (synth turns about the world origin).
        yaw, roll, pitch = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)
        t = [rng.uniform(-.17, .17) for _ in range(3)]
        c, s_ = [math.cos(math.radians(v)) for v in (yaw, pitch, roll)], \
                [math.sin(math.radians(v)) for v in (yaw, pitch, roll)]
        rz = [[c[0], -s_[0], 0], [s_[0], c[0], 0], [0, 0, 1]]
        ry = [[c[1], 0, s_[1]], [0, 1, 0], [-s_[1], 0, c[1]]]
        rx = [[1, 0, 0], [0, c[2], -s_[2]], [0, s_[2], c[2]]]
        mm = lambda a, b: [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        r = mm(mm(rz, ry), rx)
        sc = [x, y, 1.7]
        tr = [sc[i] + t[i] - sum(r[i][k] * sc[k] for k in range(3)) for i in range(3)]
        m = [yaw] + tr + [roll, pitch]
    else:
        m = [rng.uniform(-180, 180), rng.uniform(-5, 5), rng.uniform(-5, 5), 0, 0, 0]
    print("s%02d %.4f,%.4f,1.7 %s" % (k, x, y, ",".join("%.12g" % v for v in m)))
PY
seed=1
while read -r name scanner motion; do
  [ -f "$dir/scans/$name.pfm" ] || "$bin" synth --site "$site" --width "$width" --height "$height" \
      --scanner="$scanner" --seed $seed --move="$motion" --truth "$dir/truth/$name.aln" \
      --out "$dir/scans/$name.pfm" >/dev/null
  seed=$((seed + 1))
done < "$dir/setup.txt"
out="$dir/out"; work="$dir/work"
if [ "$run" = 1 ]; then
rm -rf "$out" "$work"
cmd=("$bin" run "$root/graphs/register.yaml" --var "scans=$dir/scans/s*.pfm" --var "out=$out"
     --var "initial=$initial" --threads "$threads" --memory "$memory" --work "$work"
     --progress never "${extra[@]}")
echo "== ${cmd[*]}"
echo "== load before: $(uptime | sed 's/.*load average: //')"
/usr/bin/time -f "== time: %e s wall, %U s user, %S s sys" \
  "${MEMCAP:-$root/../shared/tools/memcap}" --limit "$cap" -- "${cmd[@]}"
echo "== load after: $(uptime | sed 's/.*load average: //')"
elif [ ! -f "$out/registration.json" ]; then
  echo "register-bench.sh: --no-run, but $out holds no registration.json" >&2; exit 2
fi
python3 - "$dir" "$ideal_scans" <<'PY'
import array, json, math, os, random, re, statistics, sys
d = sys.argv[1]; idealScans = int(sys.argv[2])
def aln(path):
    lines = [l.strip() for l in open(path) if l.strip()]
    n, out, i = int(lines[0]), {}, 1
    for _ in range(n):
        name = os.path.splitext(os.path.basename(lines[i]))[0]
        out[name] = [[float(v) for v in lines[i + 2 + r].split()] for r in range(4)]
        i += 6
    return out
def mul(a, b): return [[sum(a[r][k] * b[k][c] for k in range(len(b))) for c in range(len(b[0]))] for r in range(len(a))]
def inv(m):
    rt = [[m[c][r] for c in range(3)] for r in range(3)]
    t = [-sum(rt[r][k] * m[k][3] for k in range(3)) for r in range(3)]
    return [rt[0] + [t[0]], rt[1] + [t[1]], rt[2] + [t[2]], [0, 0, 0, 1]]
def points(name):
    path = os.path.join(d, "scans", name + ".pfm")
    s = json.load(open(path + ".json"))["scanner"]
    with open(path, "rb") as f:
        f.readline(); w, h = map(int, f.readline().split()); f.readline(); start = f.tell()
        # Every 4th row and column, or fewer on large scans: about 900 x 160 points.
        stride = max(4, w // 900)
        for row in range(0, h, stride):
            f.seek(start + row * w * 12); a = array.array("f"); a.frombytes(f.read(w * 12))
            for k in range(0, 3 * w, 3 * stride):
                p = a[k:k + 3]
                if (p[0] or p[1] or p[2]) and sum((p[i] - s[i]) ** 2 for i in range(3)) <= 1600:
                    yield p
def error(name, expected, got):
    diff = mul(inv(expected), got)
    angle = math.degrees(math.acos(max(-1, min(1, (diff[0][0] + diff[1][1] + diff[2][2] - 1) / 2))))
    total, n = 0.0, 0
    for p in points(name):
        q = [sum((expected[r][c] - got[r][c]) * (p[c] if c < 3 else 1) for c in range(4)) for r in range(3)]
        total += sum(v * v for v in q); n += 1
    return angle, math.sqrt(total / max(n, 1))
report = json.load(open(os.path.join(d, "out", "registration.json")))
names = [s["name"] for s in report["scans"]]
truth = {n: aln(os.path.join(d, "truth", n + ".aln"))[n] for n in names}
def motion(p): return [p["motion"][4 * r:4 * r + 4] for r in range(4)]
def trueMotion(p): return mul(inv(truth[p["target"]]), truth[p["source"]])
def weightOf(p): return [p["graph_information"][6 * r:6 * r + 6] for r in range(6)]
if not os.path.exists(os.path.join(d, "out", "scans.aln")):
    # The run failed (the scans did not join up): what each converged pair got, worst first.
    print("== no scans.aln: %s" % report.get("error", "")[:160])
    errors = [(error(p["source"], trueMotion(p), motion(p)), p)
              for p in report["pairs"] if p["converged"]]
    for e, p in sorted(errors, key=lambda x: -x[0][1]):
        print("pair %s-%s %12.5f deg %10.3f mm %s" % (p["target"], p["source"], e[0], e[1] * 1000,
                                                   p["status"]))
    sys.exit(0)
result = aln(os.path.join(d, "out", "scans.aln"))
ident = report["identity_scan"]
expected = {n: mul(inv(truth[ident]), truth[n]) for n in names}
pairs = {(p["target"], p["source"]): p for p in report["pairs"] if p["status"] == "kept"}
# A chain of pairwise steps between neighbours (the next scan, around the ring or along the
# facade), breadth first from the identity scan. Next as the names number the scans (s99, s100),
# as register orders them.
survey = sorted(names, key=lambda s: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)])
chain, todo = {ident: [[1.0 if r == c else 0.0 for c in range(4)] for r in range(4)]}, [ident]
while todo:
    a = todo.pop(0); i = survey.index(a)
    for j in (i - 1, i + 1):
        b = survey[j % len(survey)]
        if b in chain: continue
        if (a, b) in pairs: chain[b] = mul(chain[a], motion(pairs[(a, b)]))
        elif (b, a) in pairs: chain[b] = mul(chain[a], inv(motion(pairs[(b, a)])))
        else: continue
        todo.append(b)
kept = sum(p["status"] == "kept" for p in report["pairs"])
print("== %d scans, identity %s, %d pairs considered, %d kept" % (len(names), ident, len(report["pairs"]), kept))
print("%-6s %12s %12s %14s %14s" % ("scan", "global deg", "global mm", "chain deg", "chain mm"))
worst = [0, 0]; worstChain = [0, 0]
for n in names:
    g = error(n, expected[n], result[n])
    c = error(n, expected[n], chain[n]) if n in chain else (float("nan"), float("nan"))
    worst = [max(worst[0], g[0]), max(worst[1], g[1])]
    if n in chain: worstChain = [max(worstChain[0], c[0]), max(worstChain[1], c[1])]
    print("%-6s %12.5f %12.3f %14.5f %14.3f" % (n, g[0], g[1] * 1000, c[0], c[1] * 1000))
print("== worst: global %.5f deg, %.3f mm RMS; chain %.5f deg, %.3f mm RMS"
      % (worst[0], worst[1] * 1000, worstChain[0], worstChain[1] * 1000))
# The gauge removed: the rigid motion G that best maps every scan's returns as the result places
# them onto where the truth does (least squares over every 16th of the points above, three
# Gauss-Newton steps from the identity).
def solve(a, b):
    n = len(b); m = [a[i][:] + [b[i]] for i in range(n)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c])); m[c], m[p] = m[p], m[c]
        for r in range(n):
            if r != c:
                f = m[r][c] / m[c][c]
                for k in range(c, n + 1): m[r][k] -= f * m[c][k]
    return [m[i][n] / m[i][i] for i in range(n)]
def apply(m, p): return [sum(m[r][c] * p[c] for c in range(3)) + m[r][3] for r in range(3)]
fitPoints = {n: list(points(n))[::16] for n in names}
gauge = [[1.0 if r == c else 0.0 for c in range(4)] for r in range(4)]
for _ in range(3):
    a, b = [[0.0] * 6 for _ in range(6)], [0.0] * 6
    for n in names:
        m = mul(gauge, result[n])
        for p in fitPoints[n]:
            q, t = apply(m, p), apply(expected[n], p)
            jac = [[0, q[2], -q[1], 1, 0, 0], [-q[2], 0, q[0], 0, 1, 0], [q[1], -q[0], 0, 0, 0, 1]]
            for i in range(3):
                for u in range(6):
                    b[u] += jac[i][u] * (t[i] - q[i])
                    for v in range(6): a[u][v] += jac[i][u] * jac[i][v]
    x = solve(a, b); w = x[:3]; th = math.sqrt(sum(v * v for v in w))
    k = [v / th for v in w] if th > 0 else [0.0, 0.0, 1.0]; c, s = math.cos(th), math.sin(th); C = 1 - c
    rot = [[c + k[0] * k[0] * C, k[0] * k[1] * C - k[2] * s, k[0] * k[2] * C + k[1] * s],
           [k[1] * k[0] * C + k[2] * s, c + k[1] * k[1] * C, k[1] * k[2] * C - k[0] * s],
           [k[2] * k[0] * C - k[1] * s, k[2] * k[1] * C + k[0] * s, c + k[2] * k[2] * C]]
    gauge = mul([rot[0] + [x[3]], rot[1] + [x[4]], rot[2] + [x[5]], [0, 0, 0, 1]], gauge)
worstFitted = [0, 0]
for n in names:
    g = error(n, expected[n], mul(gauge, result[n]))
    worstFitted = [max(worstFitted[0], g[0]), max(worstFitted[1], g[1])]
print("== worst with the gauge removed: %.5f deg, %.3f mm RMS (the fit moved the result by %.5f deg, %.3f mm)"
      % (worstFitted[0], worstFitted[1] * 1000,
         math.degrees(math.acos(max(-1, min(1, (gauge[0][0] + gauge[1][1] + gauge[2][2] - 1) / 2)))),
         math.sqrt(sum(gauge[i][3] ** 2 for i in range(3))) * 1000))
# What is left after the gauge that no loop closure sees: the layout's scale (the scans' centres
# spread wider, +, or narrower, −, than the truth's, as when every pair lengthens or shortens its
# baseline) and a yaw the scans share about their own centres (as when every pair turns it).
def centre(m, n):
    q = [apply(m, p) for p in fitPoints[n]]
    return [sum(v[i] for v in q) / len(q) for i in range(3)]
got = {n: centre(mul(gauge, result[n]), n) for n in names}
want = {n: centre(expected[n], n) for n in names}
def spread(c):
    mean = [sum(c[n][i] for n in names) / len(names) for i in range(3)]
    return sum((c[n][i] - mean[i]) ** 2 for n in names for i in range(3))
def yawOf(n):
    m, e = mul(gauge, result[n]), expected[n]
    r = [[sum(e[k][i] * m[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return (r[1][0] - r[0][1]) / 2
if len(names) > 2 and spread(got) > 0:
    print("== after the gauge: the layout's scale %+.1f ppm; the scans' shared yaw %+.2f mdeg (each scan's %+.2f to %+.2f)"
          % ((math.sqrt(spread(got) / spread(want)) - 1) * 1e6,
             math.degrees(sum(yawOf(n) for n in names) / len(names)) * 1000,
             math.degrees(min(yawOf(n) for n in names)) * 1000,
             math.degrees(max(yawOf(n) for n in names)) * 1000))
# An ideal solve on this graph: every kept pair off by a draw from the covariance its own weight
# claims (graph_information⁻¹), the graph solved with those weights (the best linear unbiased
# solve), the worst pose with the gauge removed over the best pair, both as above (RMS over the
# scans' returns). How far the issue's ratio can fall when the pairs are unbiased and weighted
# exactly right. Linearized about the truth; 400 draws, seed 1.
def transpose(a): return [list(r) for r in zip(*a)]
def skew(q): return [[0, -q[2], q[1]], [q[2], 0, -q[0]], [-q[1], q[0], 0]]
def adjoint(m):
    # Of a rigid motion on (rx, ry, rz, tx, ty, tz): [[R, 0], [t^ R, R]].
    r = [row[:3] for row in m[:3]]; tr = mul(skew([m[0][3], m[1][3], m[2][3]]), r)
    return [r[i] + [0, 0, 0] for i in range(3)] + [tr[i] + r[i] for i in range(3)]
def cholesky(a):
    n = len(a); l = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            v = a[i][j] - sum(l[i][k] * l[j][k] for k in range(j))
            l[i][j] = math.sqrt(v) if i == j else v / l[j][j]
    return l
def solveLower(l, b):
    x = []
    for i in range(len(b)): x.append((b[i] - sum(l[i][k] * x[k] for k in range(i))) / l[i][i])
    return x
def solveUpper(l, b):  # lᵀ x = b
    n = len(b); x = [0.0] * n
    for i in reversed(range(n)): x[i] = (b[i] - sum(l[k][i] * x[k] for k in range(i + 1, n))) / l[i][i]
    return x
def leverage(m, pts):
    lev = [[0.0] * 6 for _ in range(6)]
    for p in pts:
        q = apply(m, p); j = [[-v for v in row] + [1.0 if c == r else 0.0 for c in range(3)] for r, row in enumerate(skew(q))]
        for u in range(6):
            for v in range(6): lev[u][v] += sum(j[i][u] * j[i][v] for i in range(3))
    return [[v / max(len(pts), 1) for v in row] for row in lev]
def quad(a, x): return sum(x[u] * a[u][v] * x[v] for u in range(6) for v in range(6))
graph = [p for p in report["pairs"] if p["status"] == "kept" and p.get("graph_information")]
unknown = [n for n in names if n != ident]
if graph and unknown and len(names) > idealScans:
    print("== an ideal solve on this graph: not drawn for more than %d scans (pure Python, cubic in the scans; --ideal-scans)" % idealScans)
elif graph and unknown:
    at = {n: 6 * k for k, n in enumerate(unknown)}
    size = 6 * len(unknown); h = [[0.0] * size for _ in range(size)]
    edges = []
    for p in graph:
        w = weightOf(p)
        a = adjoint(inv(expected[p["target"]])); atw = mul(transpose(a), w); atwa = mul(atw, a)
        for x, sx in ((p["source"], 1), (p["target"], -1)):
            for y, sy in ((p["source"], 1), (p["target"], -1)):
                if x == ident or y == ident: continue
                for u in range(6):
                    for v in range(6): h[at[x] + u][at[y] + v] += sx * sy * atwa[u][v]
        relative = trueMotion(p)
        edges.append((p, cholesky(w), atw, leverage(relative, fitPoints[p["source"]])))
    factor = cholesky(h)
    levs = {n: leverage(expected[n], fitPoints[n]) for n in names}
    total = [[sum(levs[n][u][v] for n in names) for v in range(6)] for u in range(6)]
    totalFactor = cholesky(total)
    draw = random.Random(1); ratios = []; toMedian = []
    for _ in range(400):
        b = [0.0] * size; drawn = []
        for p, c, atw, lev in edges:
            eps = solveUpper(c, [draw.gauss(0, 1) for _ in range(6)])  # covariance (C Cᵀ)⁻¹
            drawn.append(math.sqrt(quad(lev, eps)))
            g = [sum(atw[u][k] * eps[k] for k in range(6)) for u in range(6)]
            for x, sx in ((p["source"], 1), (p["target"], -1)):
                if x != ident:
                    for u in range(6): b[at[x] + u] += sx * g[u]
        x = solveUpper(factor, solveLower(factor, b))
        delta = {n: (x[at[n]:at[n] + 6] if n != ident else [0.0] * 6) for n in names}
        pull = [sum(levs[n][u][v] * delta[n][v] for n in names for v in range(6)) for u in range(6)]
        gauge6 = solveUpper(totalFactor, solveLower(totalFactor, pull))
        worstIdeal = max(math.sqrt(quad(levs[n], [delta[n][u] - gauge6[u] for u in range(6)])) for n in names)
        ratios.append(worstIdeal / min(drawn))
        toMedian.append(worstIdeal / statistics.median(drawn))
    ratios.sort(); toMedian.sort()
    print("== an ideal solve on this graph (each pair off by a draw from its own weight's covariance): worst with the gauge removed / best pair, median %.2f (10-90 %%: %.2f-%.2f), within 2 in %.1f %% of 400 draws; / the median pair, median %.2f (10-90 %%: %.2f-%.2f)"
          % (ratios[200], ratios[40], ratios[360], 100.0 * sum(r <= 2 for r in ratios) / len(ratios),
             toMedian[200], toMedian[40], toMedian[360]))
# Each kept pair's error against its weight: eᵀ W e, e its motion's error as a left perturbation
# in the target's frame (rx, ry, rz, tx, ty, tz), W its graph_information. Pairs off by what
# their weights claim give a median of 5.35 (χ² with 6 degrees of freedom); more: the weights
# claim too much; a few far above the rest: those pairs are biased beyond their weights.
def weighed(p):
    e = mul(motion(p), inv(trueMotion(p)))
    eps = [(e[2][1] - e[1][2]) / 2, (e[0][2] - e[2][0]) / 2, (e[1][0] - e[0][1]) / 2] + [e[r][3] for r in range(3)]
    return quad(weightOf(p), eps)
if graph:
    w = sorted(weighed(p) for p in graph)
    print("== the pairs' errors against their weights: e'We median %.2f (10-90 %%: %.2f-%.2f), where pairs off by what their weights claim give 5.35"
          % (statistics.median(w), w[len(w) // 10], w[(9 * len(w)) // 10]))
pairErrors = [error(p["source"], trueMotion(p), motion(p)) +
              (p["target"], p["source"]) for p in report["pairs"] if p["status"] == "kept"]
for e in sorted(pairErrors, key=lambda e: -e[1]):
    print("pair %s-%s %12.5f deg %10.3f mm kept" % (e[2], e[3], e[0], e[1] * 1000))
if pairErrors:
    b = min(pairErrors, key=lambda e: e[1])
    print("== best pair %s-%s: %.5f deg, %.3f mm RMS; worst global / best pair: %.2f, with the gauge removed: %.2f"
          % (b[2], b[3], b[0], b[1] * 1000, worst[1] / b[1] if b[1] > 0 else float("inf"),
             worstFitted[1] / b[1] if b[1] > 0 else float("inf")))
    m = statistics.median(e[1] for e in pairErrors)
    print("== median pair (of %d kept): %.3f mm RMS; worst with the gauge removed / median pair: %.2f"
          % (len(pairErrors), m * 1000, worstFitted[1] / m if m > 0 else float("inf")))
PY
