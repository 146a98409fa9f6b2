#!/usr/bin/env bash
# What a user gets from an install, checked outside the source tree:
#  1. cmake --install into a fresh prefix; a small project of its own finds OmniKit there
#     (find_package(OmniKit)), builds and runs against the installed headers, archives and rig;
#  2. the installed omni works from any folder and takes its default rig from <prefix>/share/omnikit
#     (not the working folder, not the source tree): a broken installed copy makes it fail;
#  3. scripts/package's .deb: apt would install it here (its Depends resolve), and installed with
#     dpkg --root into an empty root it runs omni --version, omni sim, omni vio and omni eval ate
#     from another folder; the unit, the config and the conffile are where the README says.
#   tests/install/install_test.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=$(cd "$1" && pwd)
build=$(cd "$2" && pwd)
tmp=$(mktemp -d /tmp/omnikit_install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "install_test: $*" >&2; exit 1; }

echo "== cmake --install + find_package(OmniKit)"
cmake --install "$build" --prefix "$tmp/prefix" >"$tmp/install.log" || { cat "$tmp/install.log"; fail "cmake --install failed"; }
for f in bin/omni share/omnikit/hw/omninxt/fisheye_cams.yaml lib/cmake/OmniKit/OmniKitConfig.cmake include/omni/core/rig.h \
         lib/libomni_vio.a etc/omnikit/live.yaml lib/systemd/system/omnikit-live.service; do
  [[ -e "$tmp/prefix/$f" ]] || fail "cmake --install did not install $f"
done
grep -q "camchain: $tmp/prefix/share/omnikit/hw/omninxt/fisheye_cams.yaml" "$tmp/prefix/etc/omnikit/live.yaml" ||
  fail "the installed live.yaml does not name the installed rig"
cp -r "$src/tests/install/example" "$tmp/example_src"  # A project outside the source tree.
cmake -S "$tmp/example_src" -B "$tmp/example" -G Ninja -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release \
  >"$tmp/example.log" 2>&1 || { cat "$tmp/example.log"; fail "the example project does not configure against the install"; }
cmake --build "$tmp/example" >>"$tmp/example.log" 2>&1 || { cat "$tmp/example.log"; fail "the example project does not build"; }
grep -q "$src" "$tmp/example/build.ninja" && fail "the example project's build names the source tree ($src)"
"$tmp/example/omnikit_example" || fail "the example program failed"

echo "== the installed omni, from another folder"
mkdir -p "$tmp/elsewhere" && cd "$tmp/elsewhere"
"$tmp/prefix/bin/omni" --version | grep -q "^omni [0-9]" || fail "omni --version"
"$tmp/prefix/bin/omni" sim --duration 5 --resolution 160x90 --out sim.mcap >/dev/null || fail "omni sim from $tmp/elsewhere"
cp "$tmp/prefix/share/omnikit/hw/omninxt/imu.yaml" imu.good
echo "not: [a, kalibr imu file" > "$tmp/prefix/share/omnikit/hw/omninxt/imu.yaml"
if "$tmp/prefix/bin/omni" sim --duration 5 --resolution 160x90 --out sim2.mcap >out.txt 2>&1; then
  fail "omni sim did not read the installed imu.yaml (it succeeded with a broken one)"
fi
grep -q "$tmp/prefix/share/omnikit/hw/omninxt/imu.yaml" out.txt || { cat out.txt; fail "the error does not name the installed file"; }
cp imu.good "$tmp/prefix/share/omnikit/hw/omninxt/imu.yaml"

echo "== the guides: installed, and the first flight's runnable blocks against the installed omni alone"
for f in share/doc/omnikit/guide/first-flight.md share/doc/omnikit/reference/commands.md share/omnikit/hw/targets/aprilgrid_6x6.yaml \
         share/omnikit/batch_vio/presets/fine.yaml; do
  [[ -e "$tmp/prefix/$f" ]] || fail "cmake --install did not install $f"
done
PATH="$tmp/prefix/bin:$PATH" OMNI_BIN_DIR=installed /usr/bin/python3 "$src/scripts/test_docs" --page guide/first-flight.md ||
  fail "the first-flight guide does not run against the installed omni"

echo "== the Debian package"
"$src/scripts/package" "$build" | tee "$tmp/package.txt"
deb=$(sed -n 's/^package: //p' "$tmp/package.txt")
[[ -f "$deb" ]] || fail "scripts/package made no .deb"
[[ $(basename "$deb") =~ ^omnikit_[0-9.]+_(amd64|arm64)\.deb$ ]] || fail "unexpected package name $(basename "$deb")"
dpkg-deb --field "$deb" Depends | grep -q "libceres\|libgoogle-glog\|libopencv-core" || fail "Depends lacks the shared libraries (shlibdeps)"
dpkg-deb --info "$deb" conffiles | grep -qx "/etc/omnikit/live.yaml" || fail "/etc/omnikit/live.yaml is not a conffile"
if command -v apt-get >/dev/null; then
  apt-get install -s "$deb" >"$tmp/apt.txt" 2>&1 || { cat "$tmp/apt.txt"; fail "apt cannot install the package here (unmet dependencies?)"; }
fi
root="$tmp/root"
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates" "$root/tmp"
touch "$root/var/lib/dpkg/status" "$root/var/lib/dpkg/available"
# The root is empty: its dependencies are the host's (checked by apt above), so not enforced here.
dpkg --root="$root" --force-depends --force-not-root --log=/dev/null -i "$deb" >"$tmp/dpkg.txt" 2>&1 || { cat "$tmp/dpkg.txt"; fail "dpkg -i into $root failed"; }
dpkg --root="$root" -s omnikit | grep -q "Status: install ok installed" || fail "dpkg does not list omnikit as installed in $root"
[[ -f "$root/lib/systemd/system/omnikit-live.service" || -f "$root/usr/lib/systemd/system/omnikit-live.service" ]] || fail "no systemd unit"
grep -q "ExecStart=.*/usr/bin/omni live --config /etc/omnikit/live.yaml" "$root/usr/lib/systemd/system/omnikit-live.service" || fail "the unit's ExecStart"
if command -v systemd-analyze >/dev/null; then
  systemd-analyze verify "$root/usr/lib/systemd/system/omnikit-live.service" 2>&1 | grep -v "omni\b.*is not executable\|Command /usr/bin/omni" | grep -i "error\|invalid\|unknown" && fail "systemd-analyze verify"
fi
mkdir -p "$tmp/flight" && cd "$tmp/flight"
"$root/usr/bin/omni" --version
"$root/usr/bin/omni" sim --scenario circle --duration 6 --resolution 320x180 --seed 3 --out f.mcap --gt-tum gt.tum >/dev/null || fail "packaged omni sim"
"$root/usr/bin/omni" vio f.mcap --out est.tum >/dev/null || fail "packaged omni vio"
"$root/usr/bin/omni" eval ate --ref gt.tum --est est.tum --json ate.json >/dev/null || fail "packaged omni eval ate"
/usr/bin/python3 -c 'import json,sys; d=json.load(open("ate.json")); r=d["translation"]["rmse"]; print("packaged sim -> vio -> eval: ATE %.4f m over %d poses" % (r, d["n"])); sys.exit(0 if d["n"] > 50 and r < 0.05 else 1)' ||
  fail "the packaged pipeline's ATE is off"
echo "install_test: ok"
