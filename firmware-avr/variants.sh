# Sourced by build.sh and build-pil.sh: firmware-avr/variants.toml's rows,
# and the cargo features and environment a row builds with.
# The table's rows as name|gains|start|arithmetic|mutation (its keys are one
# per line, `key = "value"`; anything else in a row is for the tests).
rows() {
  awk '
    function flush() { if (name != "") print name "|" gains "|" start "|" arith "|" mut }
    /^\[\[variant\]\]/ { flush(); name = ""; gains = ""; start = "homing"; arith = "float"; mut = ""; next }
    /^[a-z_]+ = "/ {
      key = $1; val = $0; sub(/^[a-z_]+ = "/, "", val); sub(/".*$/, "", val)
      if (key == "name") name = val; else if (key == "gains") gains = val
      else if (key == "start") start = val; else if (key == "arithmetic") arith = val
      else if (key == "mutation") mut = val
    }
    END { flush() }' "$(dirname "${BASH_SOURCE[0]}")/variants.toml"
}

# What a row builds with: `variant_build NAME GAINS START ARITH MUTATION`
# sets variant_env (the FIRMWARE_* variables) and variant_features (the
# cargo features of its start mode), or says what is wrong and returns 2.
variant_build() {
  local name=$1 gains=$2 start=$3 arith=$4 mutation=$5
  local rig_dir
  rig_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/../model/rigs/seed" && pwd)"
  case "$start" in
    homing) variant_features="" ;;
    running) variant_features="start-running" ;;
    swing-up) variant_features="swing-up" ;;
    *) echo "variants.toml, $name: start = \"$start\": expected homing, running or swing-up" >&2; return 2 ;;
  esac
  [ -f "$rig_dir/$gains" ] || { echo "variants.toml, $name: gains = \"$gains\": no such file in $rig_dir" >&2; return 2; }
  variant_env=(FIRMWARE_GAINS="$rig_dir/$gains" FIRMWARE_ARITHMETIC="$arith" ${mutation:+FIRMWARE_MUTATION="$mutation"})
}
