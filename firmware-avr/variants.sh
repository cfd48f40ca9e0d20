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

# The features of a row's start mode.
start_features() { # name start
  case "$2" in
    homing) echo "" ;;
    running) echo "start-running" ;;
    swing-up) echo "swing-up" ;;
    *) echo "variants.toml, $1: start = \"$2\": expected homing, running or swing-up" >&2; return 2 ;;
  esac
}
