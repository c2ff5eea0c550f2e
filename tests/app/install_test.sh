#!/bin/sh
# Installs the build into a temporary prefix and runs the installed pdamp from another folder on
# an installed design: it must find its data (designs, bench scenes) under PREFIX/share/pdamp.
# Usage: install_test.sh BUILD_DIR
set -eu
build=$1
prefix=$(mktemp -d)
elsewhere=$(mktemp -d)
trap 'rm -rf "$prefix" "$elsewhere"' EXIT
cmake --install "$build" --prefix "$prefix" > /dev/null
cd "$elsewhere"
pdamp="$prefix/bin/pdamp"
"$pdamp" --version | grep -q '^pdamp '
"$pdamp" simulate "$prefix/share/pdamp/designs/quickstart.json" --set simulation.periods=8 \
  --set simulation.transient_periods=2 --set simulation.settle_periods=0 --json > out.json
grep -q '"ratio"' out.json
"$pdamp" bench --list > list.txt
grep -q "scenes in $prefix/share/pdamp/bench/scenes" list.txt
grep -q 'single-nograv' list.txt
for f in studies/fig17-restitution.json bench/peers/lammps/in.damper bench/reference/single-nograv.json; do
  test -f "$prefix/share/pdamp/$f"
done
test -f "$prefix/share/bash-completion/completions/pdamp"
if [ -f "$build/pdamp.1" ]; then test -f "$prefix/share/man/man1/pdamp.1"; fi
echo "installed pdamp runs from $elsewhere on $prefix/share/pdamp"
