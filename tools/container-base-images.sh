#!/usr/bin/env bash
# Makes the Dockerfile's base images, docker.io/library/debian:bookworm and :bookworm-slim, in
# podman's image store from Debian's packages when they are not there already. Where no container
# registry can be reached, this is how `podman build --pull=never` gets them: debootstrap builds a
# minimal Debian 12 from the same archive that apt on this machine uses (read from apt's own
# configuration at run time, so no host name lives in the repository), and `podman import` turns
# the tree into an image. The slim image is the same tree without documentation, manual pages and
# translations, and with dpkg told to leave them out of later installs, as Debian's slim images do.
# The images stay in podman's store, so only the first run on a machine pays for debootstrap.
#
# Usage: tools/container-base-images.sh            (needs root, debootstrap and podman)
set -euo pipefail

suite=bookworm
full_image="docker.io/library/debian:${suite}"
slim_image="docker.io/library/debian:${suite}-slim"

if podman image exists "$full_image" && podman image exists "$slim_image"; then
  echo "base-images: $full_image and $slim_image are present"
  exit 0
fi

# "ORIGIN|RELEASE|COMPONENT|URI" for every Debian package index apt reads: the archive and its
# updates and security suites, as this machine is configured to reach them.
mapfile -t indexes < <(apt-get indextargets --format '$(ORIGIN)|$(RELEASE)|$(COMPONENT)|$(REPO_URI)' \
  'Identifier: Packages' 2>/dev/null | sort -u)
archive_uri=""
for index in "${indexes[@]}"; do
  IFS='|' read -r origin release component uri <<<"$index"
  if [[ "$origin" == "Debian" && "$release" == "$suite" && "$component" == "main" ]]; then
    archive_uri="$uri"
  fi
done
if [[ -z "$archive_uri" ]]; then
  echo "base-images: apt on this machine reads no Debian '$suite main' archive (apt-get indextargets);" \
    "cannot build the base images" >&2
  exit 1
fi

work_dir="$(mktemp -d /var/tmp/fabloc-base-image.XXXXXX)"
trap 'rm -rf "$work_dir"' EXIT
root="$work_dir/root"

echo "base-images: debootstrap --variant=minbase $suite from $archive_uri"
started=$SECONDS
debootstrap --variant=minbase "$suite" "$root" "$archive_uri" >"$work_dir/debootstrap.log" 2>&1 || {
  tail -n 30 "$work_dir/debootstrap.log" >&2
  echo "base-images: debootstrap failed (log above)" >&2
  exit 1
}

# apt inside the image reads the same suites from the same places as apt here.
{
  for index in "${indexes[@]}"; do
    IFS='|' read -r origin release component uri <<<"$index"
    if [[ "$origin" == "Debian" && "$release" == "$suite"* && "$component" == "main" ]]; then
      printf 'Types: deb\nURIs: %s\nSuites: %s\nComponents: main\nSigned-By: %s\n\n' \
        "$uri" "$release" /usr/share/keyrings/debian-archive-keyring.gpg
    fi
  done
} >"$root/etc/apt/sources.list.d/debian.sources"
rm -f "$root/etc/apt/sources.list"
# A dated snapshot of the archive has expired Valid-Until fields; apt here accepts them, and so
# must apt in the image, or it refuses the very archive the image was built from.
apt-config dump | grep -E '^Acquire::Check-(Valid-Until|Date) ' >"$root/etc/apt/apt.conf.d/10fabloc-host-archive" || true
# Container images keep no apt caches (each layer would carry them).
cat >"$root/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
printf 'APT::Install-Recommends "false";\nAPT::Install-Suggests "false";\n' \
  >"$root/etc/apt/apt.conf.d/docker-no-recommends"
rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin "$root"/var/cache/apt/archives/*.deb \
  "$root"/var/log/*.log "$root"/var/log/apt/* "$root"/tmp/*
: >"$root/etc/machine-id"
printf 'base-images: debootstrap took %ds\n' "$((SECONDS - started))"

import_tree() {
  local image="$1"
  tar --numeric-owner --xattrs -C "$root" -c . |
    podman import --quiet --change 'CMD ["bash"]' --change 'ENV LANG=C.UTF-8' - "$image" >/dev/null
  echo "base-images: imported $image ($(podman image inspect --format '{{.Size}}' "$image" | numfmt --to=iec))"
}

import_tree "$full_image"

# Slim: what Debian's slim images drop, dropped now and kept out of every later install.
cat >"$root/etc/dpkg/dpkg.cfg.d/docker-slim" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/lintian/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
EOF
find "$root/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
find "$root/usr/share/doc" -mindepth 1 -type d -empty -delete
find "$root/usr/share/locale" -mindepth 1 -maxdepth 1 -not -name locale.alias -exec rm -rf {} +
rm -rf "$root"/usr/share/man/* "$root"/usr/share/groff/* "$root"/usr/share/info/* \
  "$root"/usr/share/lintian/* "$root"/usr/share/linda/*
import_tree "$slim_image"
