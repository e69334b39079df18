# Sourced by the plot scripts: installs gnuplot and jq from Debian when missing.
for tool in gnuplot:gnuplot-nox jq:jq; do
  command -v "${tool%%:*}" >/dev/null || { apt-get update -qq; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${tool##*:}" >/dev/null; }
done
