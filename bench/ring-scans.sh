# bench/ring-scans.sh — sourced by the benchmarks that need the scale benchmark's scans:
#   ring_scans BIN DIR SCANS WIDTH HEIGHT
# makes (once; kept in DIR/scans) SCANS synthetic scans on rings around the temple, 30 a ring:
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
