# Shared helpers of the download_*.sh scripts (sourced, not run).
#
# Each script fills ARCHIVES (url|relative extraction folder|sha256 or empty) and calls
# stereo_download_main "$@". Archives go to <target>/.archives/, are verified when a checksum is
# known (built-in or --checksums FILE with "sha256  name" lines), and are extracted under
# <target>. The sha256 of every archive fetched is appended to <target>/SHA256SUMS, so a later
# run (or another machine) can check its copy with --checksums <target>/SHA256SUMS.

set -euo pipefail

STEREO_DRY_RUN=0
STEREO_KEEP_ARCHIVES=0
STEREO_ACCEPT_LICENSE=0
STEREO_CHECKSUMS=""
STEREO_TARGET=""

stereo_die() {  # message [exit code]
  echo "$(basename "$0"): error: $1" >&2
  exit "${2:-1}"
}

stereo_usage_error() {
  echo "$(basename "$0"): $1" >&2
  echo "Run '$(basename "$0") --help' for usage." >&2
  exit 2
}

# Parses the options common to all scripts; the script's own options are handled by its
# stereo_parse_extra function (returns 0 and sets STEREO_SHIFT when it consumed arguments).
stereo_parse_args() {
  while [ $# -gt 0 ]; do
    case "$1" in
      -h|--help) stereo_usage; exit 0 ;;
      -n|--dry-run) STEREO_DRY_RUN=1; shift ;;
      --keep-archives) STEREO_KEEP_ARCHIVES=1; shift ;;
      --accept-license) STEREO_ACCEPT_LICENSE=1; shift ;;
      --checksums)
        [ $# -ge 2 ] || stereo_usage_error "--checksums needs a file"
        STEREO_CHECKSUMS="$2"; shift 2 ;;
      --) shift; break ;;
      -*)
        STEREO_SHIFT=0
        if declare -F stereo_parse_extra >/dev/null && stereo_parse_extra "$@"; then
          shift "$STEREO_SHIFT"
        else
          stereo_usage_error "unknown option '$1'"
        fi ;;
      *)
        [ -z "$STEREO_TARGET" ] || stereo_usage_error "only one target folder may be given (got '$STEREO_TARGET' and '$1')"
        STEREO_TARGET="$1"; shift ;;
    esac
  done
  if [ $# -gt 0 ]; then
    [ -z "$STEREO_TARGET" ] && [ $# -eq 1 ] || stereo_usage_error "only one target folder may be given"
    STEREO_TARGET="$1"
  fi
  [ -n "$STEREO_TARGET" ] || stereo_usage_error "missing the target folder"
}

stereo_fetcher() {
  if command -v curl >/dev/null 2>&1; then echo curl
  elif command -v wget >/dev/null 2>&1; then echo wget
  else stereo_die "neither curl nor wget is installed"
  fi
}

# Resumable download of $1 to $2.
stereo_fetch() {
  local url="$1" out="$2"
  if [ "$STEREO_DRY_RUN" = 1 ]; then echo "would download $url -> $out"; return; fi
  mkdir -p "$(dirname "$out")"
  echo "downloading $url"
  case "$(stereo_fetcher)" in
    curl) curl -fL --retry 3 -C - -o "$out.part" "$url" ;;
    wget) wget -c -O "$out.part" "$url" ;;
  esac
  mv "$out.part" "$out"
}

stereo_sha256() { sha256sum "$1" | cut -d' ' -f1; }

# Expected checksum of archive $1: the built-in one ($2) or the --checksums file's.
stereo_expected_sum() {
  local name="$1" builtin="$2"
  if [ -n "$builtin" ]; then echo "$builtin"; return; fi
  if [ -n "$STEREO_CHECKSUMS" ]; then
    awk -v n="$name" '$2 == n || $2 == "*" n { print $1; exit }' "$STEREO_CHECKSUMS"
  fi
}

stereo_extract() {  # archive folder
  local archive="$1" dest="$2"
  if [ "$STEREO_DRY_RUN" = 1 ]; then echo "would extract $archive -> $dest"; return; fi
  mkdir -p "$dest"
  case "$archive" in
    *.zip) command -v unzip >/dev/null || stereo_die "unzip is needed for $archive"; unzip -q -o "$archive" -d "$dest" ;;
    *.tar) tar -xf "$archive" -C "$dest" ;;
    *.tar.bz2) tar -xjf "$archive" -C "$dest" ;;
    *.tar.gz|*.tgz) tar -xzf "$archive" -C "$dest" ;;
    *.7z) command -v 7z >/dev/null || stereo_die "7z (p7zip) is needed for $archive"; 7z x -y -o"$dest" "$archive" >/dev/null ;;
    *) stereo_die "do not know how to extract $archive" ;;
  esac
}

stereo_confirm_license() {  # text
  echo "$1"
  if [ "$STEREO_ACCEPT_LICENSE" = 1 ] || [ "$STEREO_DRY_RUN" = 1 ]; then return; fi
  if [ -t 0 ]; then
    read -r -p "Do you accept these terms? [y/N] " answer
    case "$answer" in y|Y|yes|YES) return ;; esac
  fi
  stereo_die "terms not accepted (pass --accept-license to accept them non-interactively)"
}

stereo_download_main() {
  [ "${#ARCHIVES[@]}" -gt 0 ] || stereo_die "nothing selected to download"
  if [ -n "$STEREO_CHECKSUMS" ] && [ ! -f "$STEREO_CHECKSUMS" ]; then
    stereo_die "checksum file '$STEREO_CHECKSUMS' does not exist"
  fi
  [ "$STEREO_DRY_RUN" = 1 ] || command -v sha256sum >/dev/null || stereo_die "sha256sum is needed"
  [ "$STEREO_DRY_RUN" = 1 ] || stereo_fetcher >/dev/null
  local entry url sub sum name archive expected actual
  for entry in "${ARCHIVES[@]}"; do
    IFS='|' read -r url sub sum <<<"$entry"
    name="$(basename "$url")"
    archive="$STEREO_TARGET/.archives/$name"
    if [ "$STEREO_DRY_RUN" = 1 ] || [ ! -f "$archive" ]; then stereo_fetch "$url" "$archive"; fi
    expected="$(stereo_expected_sum "$name" "$sum")"
    if [ "$STEREO_DRY_RUN" = 1 ]; then
      echo "would verify $name: ${expected:-no checksum known, sha256 recorded in SHA256SUMS}"
    else
      actual="$(stereo_sha256 "$archive")"
      if [ -n "$expected" ] && [ "$expected" != "$actual" ]; then
        stereo_die "checksum mismatch for $archive: expected $expected, got $actual (delete it and retry)"
      fi
      [ -n "$expected" ] && echo "checksum ok: $name"
      grep -q " $name\$" "$STEREO_TARGET/SHA256SUMS" 2>/dev/null || echo "$actual  $name" >>"$STEREO_TARGET/SHA256SUMS"
    fi
    stereo_extract "$archive" "$STEREO_TARGET/$sub"
    if [ "$STEREO_KEEP_ARCHIVES" = 0 ] && [ "$STEREO_DRY_RUN" = 0 ]; then rm -f "$archive"; fi
  done
  if [ "$STEREO_DRY_RUN" = 1 ]; then
    echo "dry run: nothing was downloaded"
  else
    echo "done: $STEREO_TARGET (stereo::datasets::DiscoverScenes finds the scenes under it)"
  fi
}

# Common option text for the usage messages.
STEREO_COMMON_OPTIONS="Common options:
  -n, --dry-run       print what would be downloaded and extracted; touch nothing
  --keep-archives     keep the downloaded archives in <target>/.archives
  --accept-license    accept the dataset's terms without asking
  --checksums FILE    verify archives against FILE ('sha256  name' lines, e.g. a SHA256SUMS
                      written by an earlier run); the sha256 of every archive fetched is
                      appended to <target>/SHA256SUMS
  -h, --help          this text"
