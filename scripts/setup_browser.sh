#!/usr/bin/env bash
# Install Debian's Chromium where it is missing: the browser tests of the view
# (test/test_view_browser.py) render the page in it, headless, WebGL through SwiftShader.
# Needs root and apt-get; elsewhere it says what to install and those tests skip.
set -euo pipefail

if command -v chromium > /dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get > /dev/null 2>&1; then
  echo "[setup-browser] no chromium: install Debian's chromium package for the browser tests" >&2
  exit 0
fi
echo "[setup-browser] installing chromium (apt-get)"
log="$(mktemp)"
if ! { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; } > "${log}" 2>&1; then
  cat "${log}" >&2
  rm -f "${log}"
  echo "[setup-browser] failed: apt-get install chromium" >&2
  exit 1
fi
rm -f "${log}"
