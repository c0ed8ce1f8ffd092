#!/usr/bin/env bash
# Fetches Trigger Rally's car meshes (Debian package trigger-rally-data,
# GPL-2+) into a local cache for the lab and its tests. The meshes are never
# committed: run this script on every machine (CI runs it before the tests).
#
#   scripts/fetch-cars.sh            # into .cache/cars/ (next to this repo's root)
#   CRUMPLE_CARS_DIR=/tmp/cars scripts/fetch-cars.sh
#
# Idempotent: does nothing if the cache already holds the vehicle OBJs.
# Needs apt-get (Debian/Ubuntu), dpkg-deb and unzip (installed with apt-get
# if missing; run as root or with sudo rights).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dest="${CRUMPLE_CARS_DIR:-$root/.cache/cars}"

if compgen -G "$dest/vehicles/*/*.obj" >/dev/null; then
    echo "fetch-cars: cached in $dest ($(ls "$dest"/vehicles/*/*.obj | wc -l) OBJs)"
    exit 0
fi

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi

need_update=1
apt_update() {
    if [ "$need_update" -eq 1 ]; then
        "${sudo_cmd[@]}" apt-get update -qq
        need_update=0
    fi
}
if ! command -v unzip >/dev/null; then
    apt_update
    "${sudo_cmd[@]}" apt-get install -y -qq unzip >/dev/null
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
if ! apt-get download trigger-rally-data >/dev/null 2>&1; then
    apt_update
    apt-get download trigger-rally-data
fi
deb="$(ls trigger-rally-data_*.deb | head -n1)"
dpkg-deb -x "$deb" extracted
zip="$(find extracted -name data.zip | head -n1)"
if [ -z "$zip" ]; then
    echo "fetch-cars: no data.zip in $deb" >&2
    exit 1
fi
mkdir -p "$dest.tmp"
unzip -q -o "$zip" 'vehicles/*' -d "$dest.tmp"
rm -rf "$dest"
mv "$dest.tmp" "$dest"
echo "fetch-cars: $(ls "$dest"/vehicles/*/*.obj | wc -l) OBJs in $dest (GPL-2+, from $deb; do not commit)"
