# shellcheck shell=bash
# Sourced by the technique sheets (bench/path-gallery.sh,
# bench/illumination-gallery.sh): what they share. After `sheet_setup NAME
# BUILD OUT`, $svi, $work (removed on exit), $data and $out are set;
# `render_sheet SHEET.png LIGHT SIZE "T1 T2 ..." "name|options" ...` renders
# $work/<name>.vdb with each technique (EXTRA_<technique> adds options to
# that one; LIGHT_<technique>, when set, replaces LIGHT for it, and empty
# gives it no --light) and tiles the images, a row per case, printing each render's
# command, time, cache update and samples per pixel.

sheet_setup() {
  local name=$1
  svi="$2/tools/svi"
  sheet="$2/bench/svi_contact_sheet"
  out=$3
  data=../shared/data
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  [ -d "$data" ] || { echo "$name: $data is absent (the shared data sets sit beside the repository)" >&2; exit 1; }
  mkdir -p "$out"
}

render_sheet() {
  local png=$1 light=$2 size=$3 techniques=$4
  shift 4
  local tiles="" columns=0 c name opts t extra extra_var light_var t_light img t0 seconds update spp
  for t in $techniques; do columns=$((columns + 1)); done
  for c in "$@"; do
    IFS='|' read -r name opts <<<"$c"
    for t in $techniques; do
      extra_var="EXTRA_$t"
      extra=${!extra_var:-}
      light_var="LIGHT_$t"
      if [ -n "${!light_var+x}" ]; then t_light=${!light_var}; else t_light=$light; fi
      img="$work/$name-$t.png"
      t0=$(date +%s.%N)
      # shellcheck disable=SC2086  # the option strings are word lists on purpose
      "$svi" render "$work/$name.vdb" -o "$img" --technique "$t" --size "${size}x$size" ${t_light:+--light "$t_light"} $opts $extra \
        >"$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
      seconds=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
      update=$(grep -o 'updated in [0-9.]* s' "$work/log" | tail -1 || true)
      spp=$(grep -o '[0-9]* spp' "$work/log" | tail -1 || true)
      echo "svi render $name.vdb --technique $t --size ${size}x$size${t_light:+ --light $t_light} $opts $extra    # $seconds s${update:+, cache $update}${spp:+, $spp}"
      tiles+=" $name-$t=$img"
    done
  done
  # shellcheck disable=SC2086
  "$sheet" "$png" "$columns" $tiles
  echo "wrote $png ($(stat -c %s "$png") bytes)"
}
