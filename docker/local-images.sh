#!/usr/bin/env bash
# Base images made locally from Debian's packages, for a machine that reaches Debian's archive
# and PyPI but no image registry (no Docker Hub): podman then has everything docker/Dockerfile
# and docker/compose.yaml ask for.
#
#   localhost/debian-base:bookworm     debootstrap --variant=minbase bookworm, imported
#   localhost/hiika-python:bookworm    the base with `python` -> python3 (3.11): pass it as
#                                      --build-arg PYTHON_IMAGE=localhost/hiika-python:bookworm
#   docker.io/library/nginx:1.27-alpine  a stand-in built from Debian's nginx-light on the base,
#                                      under the name compose.yaml uses (nginx 1.22, wget for the
#                                      health check, the configuration at /etc/nginx/nginx.conf)
#
# Idempotent: the base image, once imported, is kept, and so is the debootstrap root
# (DEBIAN_ROOT); the images on it are rebuilt from podman's layer cache. Run as
# root (debootstrap needs it). Usage: docker/local-images.sh [--force]   (--force: debootstrap and import again)
set -euo pipefail

DEBIAN_ROOT=${DEBIAN_ROOT:-/var/tmp/hiika-debian-root}
DEBIAN_MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
BASE_IMAGE=localhost/debian-base:bookworm
PYTHON_IMAGE=localhost/hiika-python:bookworm
NGINX_IMAGE=docker.io/library/nginx:1.27-alpine
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1

have() { [ "$FORCE" = 0 ] && podman image exists "$1"; }
log() { echo "local-images: $*" >&2; }

build_dir=$(mktemp -d)
trap 'rm -rf "$build_dir"' EXIT

if have "$BASE_IMAGE"; then
    log "$BASE_IMAGE exists"
else
    # A root left half-made by an interrupted run has no python3: make it again.
    if [ ! -x "$DEBIAN_ROOT/usr/bin/python3" ] || [ "$FORCE" = 1 ]; then
        log "debootstrap bookworm into $DEBIAN_ROOT"
        rm -rf "$DEBIAN_ROOT"
        debootstrap --variant=minbase --include=python3,python3-venv,python3-pip \
            bookworm "$DEBIAN_ROOT" "$DEBIAN_MIRROR" >&2
    fi
    # The image needs no package lists or downloaded .deb files: leave them out of the tar.
    log "import $DEBIAN_ROOT as $BASE_IMAGE"
    tar -C "$DEBIAN_ROOT" --exclude=./var/cache/apt/archives/*.deb \
        --exclude=./var/lib/apt/lists/* --exclude=./proc/* --exclude=./sys/* --exclude=./dev/* \
        -c . | podman import --change 'CMD ["/bin/bash"]' - "$BASE_IMAGE" >/dev/null
fi

# The two images on the base are built every time: podman's layer cache makes that a no-op
# when nothing changed, and a change (the host's certificate authorities, a new base) is never
# missed by an image that merely exists.
log "build $PYTHON_IMAGE"
# The host's own certificate authorities (Debian's place for them, LOCAL_CA_DIR) go into
# the image too: where the host reaches PyPI through a TLS-inspecting proxy, pip in the
# image build must trust what the host trusts. None there: nothing is added.
mkdir -p "$build_dir/ca"
find "${LOCAL_CA_DIR:-/usr/local/share/ca-certificates}" -maxdepth 1 -name '*.crt' \
    -exec cp {} "$build_dir/ca/" \; 2>/dev/null || true
cat >"$build_dir/python.Containerfile" <<EOF
FROM $BASE_IMAGE
COPY ca/ /usr/local/share/ca-certificates/
RUN update-ca-certificates >/dev/null && ln -s /usr/bin/python3 /usr/local/bin/python
CMD ["python"]
EOF
podman build -q -f "$build_dir/python.Containerfile" -t "$PYTHON_IMAGE" "$build_dir" >/dev/null

log "build $NGINX_IMAGE (Debian's nginx-light)"
# The official image runs `nginx -g 'daemon off;'` on /etc/nginx/nginx.conf; -e stderr keeps
# Debian's nginx from opening its compiled-in /var/log/nginx/error.log on a read-only root.
cat >"$build_dir/nginx.Containerfile" <<EOF
FROM $BASE_IMAGE
RUN apt-get update \\
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends nginx-light wget \\
 && rm -rf /var/lib/apt/lists/*
EXPOSE 80
STOPSIGNAL SIGQUIT
CMD ["nginx", "-e", "stderr", "-g", "daemon off;"]
EOF
podman build -q --network host -f "$build_dir/nginx.Containerfile" -t "$NGINX_IMAGE" \
    "$build_dir" >/dev/null
log "ready: PYTHON_IMAGE=$PYTHON_IMAGE"
