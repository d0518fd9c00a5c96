# bench/ring-scans.sh — sourced by the benchmarks that need the scale benchmark's scans and grid:
#   ring_scans BIN DIR SCANS WIDTH HEIGHT
#   temple_voxels VOXEL      prints "nx ny nz"
#
# temple_voxels: the temple's box is x -18..18, y -9..9, z 0..9.5 m (synthetic frame), moved by
# parthenon.yaml's anchor to 0..37.8 x 0..21 x 0..12.6: whole voxels of VOXEL metres over it.
temple_voxels() {
  awk -v s="$1" 'function up(x) { return (x == int(x)) ? x : int(x) + 1 }
    BEGIN { printf "%d %d %d\n", up(37.8 / s - 1e-9), up(21 / s - 1e-9), up(12.6 / s - 1e-9) }'
}
#
# ring_scans makes (once; kept in DIR/scans) SCANS synthetic scans on rings around the temple, 30 a ring:
# ring r on an ellipse (23 + 3r) x (14 + 3r) m at 1.7 + 0.8r m, its scanners turned by half a
# step against the ring before, and prints their paths, one a line. tests/cli/scale_test.cpp
# places its scanners the same way.
ring_scans() {
  local bin=$1 dir=$2 scans=$3 width=$4 height=$5
  local per_ring=$((scans < 30 ? scans : 30)) k ring slot pos f
  mkdir -p "$dir/scans"
  for ((k = 0; k < scans; k++)); do
    ring=$((k / 30)); slot=$((k % 30))
    pos=$(awk -v r="$ring" -v s="$slot" -v n="$per_ring" 'BEGIN {
      a = 2 * 3.14159265358979 * (s + 0.5 * r) / n
      printf "%.3f,%.3f,%.3f", (23 + 3 * r) * cos(a), (14 + 3 * r) * sin(a), 1.7 + 0.8 * r }')
    f="$dir/scans/r${ring}_s$(printf %02d "$slot")_of${per_ring}.pfm"
    [ -f "$f" ] || "$bin" synth --width "$width" --height "$height" --scanner "$pos" \
        --seed $((k + 1)) --out "$f" >/dev/null || return 1
    echo "$f"
  done
}
