#!/usr/bin/env bash
# Builds the one image of the deployment, `dom:latest`, with no registry and no base image:
# a root file system staged from the host's release binary and the glibc files it links
# (ldd), imported with `docker import`. Every container runs `dom serve <service>` (or
# `dom monitor`, `dom health`) from it.
#
#   deploy/image/build.sh            # uses target/release/dom (build it first, or --cargo)
#   deploy/image/build.sh --cargo    # cargo build --release -p dom-cli first
#
# Env: DOM_BIN (default target/release/dom), DOM_IMAGE (default dom:latest).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
bin="${DOM_BIN:-target/release/dom}"
image="${DOM_IMAGE:-dom:latest}"
if [[ "${1:-}" == "--cargo" ]]; then
  cargo build --release -p dom-cli
fi
[[ -x "$bin" ]] || { echo "no $bin: run cargo build --release -p dom-cli (or pass --cargo)" >&2; exit 2; }

stage="$root/deploy/.build/rootfs"
rm -rf "$stage"
mkdir -p "$stage"/{usr/local/bin,etc/dom,data,tmp,lib64}
chmod 1777 "$stage/tmp"

# the binary, without its debug sections (line tables are for the host's profilers)
objcopy --strip-debug "$bin" "$stage/usr/local/bin/dom"

# every shared object it links, at the path ldd resolves, plus the loader
copy_lib() {
  local f="$1"
  mkdir -p "$stage$(dirname "$f")"
  cp -L "$f" "$stage$f"
}
while read -r line; do
  case "$line" in
    *"=> /"*) copy_lib "$(awk '{print $3}' <<<"$line")" ;;
    /*) copy_lib "$(awk '{print $1}' <<<"$line")" ;;
  esac
done < <(ldd "$bin")
# getaddrinfo: glibc >= 2.34 has the files/dns NSS modules built in; nsswitch tells it which
cat > "$stage/etc/nsswitch.conf" <<'NSS'
hosts: files dns
passwd: files
group: files
NSS
echo 'root:x:0:0:root:/data:/nonexistent' > "$stage/etc/passwd"
echo 'root:x:0:' > "$stage/etc/group"
: > "$stage/etc/hosts"
: > "$stage/etc/resolv.conf"
# the scenarios, so `--scenario /etc/dom/scenarios/<name>.toml` works without a mount
cp -r sim/scenarios "$stage/etc/dom/scenarios"

docker rmi -f "$image" >/dev/null 2>&1 || true
tar -C "$stage" --numeric-owner --owner=0 --group=0 -c . | docker import \
  --change 'ENTRYPOINT ["/usr/local/bin/dom"]' \
  --change 'WORKDIR /data' \
  --change 'ENV RUST_LOG=warn,dom=info' \
  --message "dom $(git rev-parse --short HEAD 2>/dev/null || echo unknown) from $bin" \
  - "$image" >/dev/null
docker run --rm "$image" --version
docker image ls "$image" --format '{{.Repository}}:{{.Tag}} {{.Size}}'
