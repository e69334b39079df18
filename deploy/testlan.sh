#!/usr/bin/env bash
# A test LAN on this machine: N hosts as network namespaces on one bridge, each with an sshd, so
# that a cluster config can put nodes "on other hosts" and deploy/cluster.sh reaches them by ssh.
# Needs root and the packages of `deploy/install-deps.sh --testlan`. docs/lan.md has the layout
# and the measured shaping.
#
#   deploy/testlan.sh up NAME N          # NAME-br (bridge br0) and hosts NAME-h1..NAME-hN
#   deploy/testlan.sh shape NAME [HOST...] [--delay MS] [--loss PCT] [--rate MBIT]
#                                        # replaces the shaping of HOST (default: every host);
#                                        # no option: no shaping. All of it acts on the host's lan0:
#                                        # delay and loss on ingress, rate on egress (so a delay of
#                                        # D on every host is D each way, RTT 2 D)
#   deploy/testlan.sh link NAME HOST down|up       # the host sees its link go (carrier down)
#   deploy/testlan.sh partition NAME HOST on|off   # silent: the bridge port stops forwarding
#   deploy/testlan.sh exec NAME HOST CMD...        # run CMD on the host
#   deploy/testlan.sh addr NAME HOST               # print the host's address
#   deploy/testlan.sh check NAME [FROM TO [MB]]    # TCP round trip and throughput FROM -> TO
#                                                  # (default h1 -> h2, 20 MB; port 4799)
#   deploy/testlan.sh down NAME                    # kill every process in its namespaces, delete them
#
# HOST is hK or K (1..N). Host hK is 10.77.0.(10+K)/24 on its veth lan0, and is known by the name
# hK on every host (/etc/netns/NAME-hK/hosts, which `ip netns exec` mounts over /etc/hosts).
# `ip netns exec NAME-h1 ssh 10.77.0.12 CMD` (or `ssh h2 CMD`) runs CMD as root on h2 without a
# prompt: a per-LAN client key and ssh_config (/etc/netns/NAME-hK/ssh). Nothing is added to the
# root namespace but the namespaces, /etc/netns/NAME-* and the state folder /run/ecove-testlan/NAME.
# The delay program (deploy/tools/nfq_delay.c) is compiled once into ${XDG_CACHE_HOME:-~/.cache}/ecove.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
me=deploy/testlan.sh
die() { echo "$me: $*" >&2; exit 2; }
usage() { sed -n '5,19p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 2 ] || usage
cmd=$1
lan=$2
shift 2
# The LAN's name is part of namespace and interface names (15 bytes at most: NAME-br...).
[[ "$lan" =~ ^[a-z][a-z0-9]{0,7}$ ]] || die "LAN name '$lan': expected 1 to 8 lowercase letters or digits, starting with a letter"
state=/run/ecove-testlan/$lan
brns=$lan-br
[ "$(id -u)" -eq 0 ] || die "needs root (network namespaces)"

hosts_of() { # the LAN's host numbers, from the namespaces that exist
  ip netns list | awk -v p="^$lan-h[0-9]+\$" '$1 ~ p { sub(/.*-h/, "", $1); print $1 }' | sort -n
}
host_number() { # hK or K -> K, checked against the namespaces
  local k=${1#h}
  [[ "$k" =~ ^[0-9]+$ ]] && ip netns list | awk '{print $1}' | grep -qx "$lan-h$k" || die "no host '$1' in LAN $lan (hosts: $(hosts_of | sed 's/^/h/' | tr '\n' ' '))"
  echo "$k"
}
addr_of() { echo "10.77.0.$((10 + $1))"; }

# Every process whose network namespace is one of the LAN's: sshd, nfq_delay, ssh sessions and
# whatever they started. TERM, up to 2 s, then KILL.
kill_all_in() {
  local ns pids=() p
  for ns in "$@"; do
    while read -r p; do [ -n "$p" ] && pids+=("$p"); done < <(ip netns pids "$ns" 2>/dev/null || true)
  done
  [ ${#pids[@]} -gt 0 ] || return 0
  kill -TERM "${pids[@]}" 2>/dev/null || true
  for _ in $(seq 20); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive -eq 0 ] && return 0
    sleep 0.1
  done
  kill -KILL "${pids[@]}" 2>/dev/null || true
}

lan_down() {
  local nss=() ns
  while read -r ns; do nss+=("$ns"); done < <(ip netns list | awk -v p="^$lan-(br|h[0-9]+)\$" '$1 ~ p { print $1 }')
  [ ${#nss[@]} -gt 0 ] && kill_all_in "${nss[@]}"
  for ns in "${nss[@]}"; do ip netns del "$ns"; done
  rm -rf "$state" /etc/netns/"$lan"-h*
}

nfq_binary() { # compiled once per source version
  local src=$root/deploy/tools/nfq_delay.c cache=${XDG_CACHE_HOME:-$HOME/.cache}/ecove
  local bin
  bin=$cache/nfq_delay-$(sha256sum "$src" | cut -c1-12)
  if [ ! -x "$bin" ]; then
    mkdir -p "$cache"
    cc -O2 -o "$bin.tmp.$$" "$src" -lnetfilter_queue -lnfnetlink ||
      die "cannot compile $src (apt libnetfilter-queue-dev: deploy/install-deps.sh --testlan)"
    mv "$bin.tmp.$$" "$bin"
  fi
  echo "$bin"
}

unshape() { # $1: host number
  local ns=$lan-h$1 pidf=$state/h$1/nfq.pid
  if [ -f "$pidf" ]; then
    local p
    p=$(cat "$pidf")
    # Ours only while it still runs in this host's namespace (a PID can be reused).
    ip netns pids "$ns" | grep -qx "$p" && kill -TERM "$p" 2>/dev/null || true
    rm -f "$pidf"
  fi
  tc -n "$ns" qdisc del dev lan0 root 2>/dev/null || true
  ip -n "$ns" link set dev lan0 gso_max_size 65536 txqueuelen 1000
  ip netns exec "$ns" iptables -F INPUT
  ip netns exec "$ns" iptables -t mangle -F PREROUTING
}

case "$cmd" in
  up)
    [ $# -eq 1 ] && [[ "$1" =~ ^[0-9]+$ ]] && [ "$1" -ge 1 ] && [ "$1" -le 32 ] || die "up NAME N: expected N from 1 to 32"
    n=$1
    for tool in sshd iptables tc ssh-keygen cc; do
      command -v "$tool" >/dev/null || [ -x "/usr/sbin/$tool" ] || die "no $tool (deploy/install-deps.sh --testlan)"
    done
    [ -z "$(ip netns list | awk -v p="^$lan-(br|h[0-9]+)\$" '$1 ~ p')" ] || die "LAN $lan exists (deploy/testlan.sh down $lan first)"
    trap 'echo "$me: up failed; tearing down LAN $lan" >&2; lan_down' ERR
    nfq_binary >/dev/null # fail now, not at the first shape
    mkdir -p "$state" /run/sshd
    chmod 700 "$state"
    ssh-keygen -q -t ed25519 -N '' -C "ecove-testlan-$lan" -f "$state/client_key"
    cp "$state/client_key.pub" "$state/authorized_keys"
    ip netns add "$brns"
    ip -n "$brns" link add br0 type bridge stp_state 0 forward_delay 0
    ip -n "$brns" link set br0 up
    ip -n "$brns" link set lo up
    hosts_file=$state/hosts
    printf '127.0.0.1 localhost\n' >"$hosts_file"
    for k in $(seq "$n"); do printf '%s h%d\n' "$(addr_of "$k")" "$k" >>"$hosts_file"; done
    for k in $(seq "$n"); do
      ns=$lan-h$k
      a=$(addr_of "$k")
      d=$state/h$k
      mkdir -p "$d"
      ip netns add "$ns"
      ip netns exec "$ns" sysctl -qw net.ipv6.conf.all.disable_ipv6=1 net.ipv6.conf.default.disable_ipv6=1
      ip -n "$brns" link add "p-h$k" type veth peer name lan0 netns "$ns"
      ip -n "$brns" link set "p-h$k" master br0 up
      ip -n "$ns" link set lo up
      ip -n "$ns" addr add "$a/24" dev lan0
      ip -n "$ns" link set lan0 up
      # Files here replace /etc/NAME inside `ip netns exec` (the whole /etc/ssh folder for ssh).
      mkdir -p "/etc/netns/$ns/ssh"
      cp "$hosts_file" "/etc/netns/$ns/hosts"
      cat >"/etc/netns/$ns/ssh/ssh_config" <<EOF
Host *
  User root
  IdentityFile $state/client_key
  IdentitiesOnly yes
  BatchMode yes
  StrictHostKeyChecking no
  UserKnownHostsFile /dev/null
  LogLevel ERROR
  ConnectTimeout 10
EOF
      ssh-keygen -q -t ed25519 -N '' -f "$d/host_key"
      cat >"$d/sshd_config" <<EOF
ListenAddress $a
Port 22
HostKey $d/host_key
AuthorizedKeysFile $state/authorized_keys
PidFile $d/sshd.pid
PermitRootLogin prohibit-password
PasswordAuthentication no
KbdInteractiveAuthentication no
UsePAM no
StrictModes no
PrintMotd no
Subsystem sftp internal-sftp
MaxStartups 200
MaxSessions 200
LogLevel ERROR
EOF
      # sshd forks into the background once it listens and writes its PID file.
      ip netns exec "$ns" /usr/sbin/sshd -f "$d/sshd_config" -E "$d/sshd.log"
    done
    # Every host reaches every other by ssh (also checks each sshd is up).
    for k in $(seq "$n"); do
      to=$(( k % n + 1 ))
      ok=0
      for _ in $(seq 50); do
        ip netns exec "$lan-h$k" ssh "h$to" true 2>/dev/null && { ok=1; break; }
        sleep 0.1
      done
      [ $ok -eq 1 ] || { cat "$state/h$to/sshd.log" >&2 || true; die "ssh from h$k to h$to ($(addr_of "$to")) failed"; }
    done
    trap - ERR
    echo "$me: LAN $lan up: $(for k in $(seq "$n"); do printf 'h%d=%s ' "$k" "$(addr_of "$k")"; done)"
    ;;
  shape)
    hs=() delay="" loss="" rate=""
    while [ $# -gt 0 ]; do
      case "$1" in
        --delay) [ $# -ge 2 ] || die "--delay MS"; delay=$2; shift 2 ;;
        --loss) [ $# -ge 2 ] || die "--loss PCT"; loss=$2; shift 2 ;;
        --rate) [ $# -ge 2 ] || die "--rate MBIT"; rate=$2; shift 2 ;;
        -*) die "shape: unknown option $1 (expected --delay MS, --loss PCT, --rate MBIT)" ;;
        *) hs+=("$(host_number "$1")"); shift ;;
      esac
    done
    num='^[0-9]+([.][0-9]+)?$'
    [ -z "$delay" ] || { [[ "$delay" =~ $num ]] && awk -v d="$delay" 'BEGIN { exit !(d <= 10000) }'; } || die "--delay $delay: expected milliseconds, 0 to 10000"
    [ -z "$loss" ] || { [[ "$loss" =~ $num ]] && awk -v l="$loss" 'BEGIN { exit !(l <= 100) }'; } || die "--loss $loss: expected a percentage, 0 to 100"
    [ -z "$rate" ] || { [[ "$rate" =~ $num ]] && awk -v r="$rate" 'BEGIN { exit !(r > 0 && r <= 100000) }'; } || die "--rate $rate: expected Mbit/s above 0, at most 100000"
    [ ${#hs[@]} -gt 0 ] || mapfile -t hs < <(hosts_of)
    [ ${#hs[@]} -gt 0 ] || die "no LAN $lan"
    [ -z "$delay" ] || nfq=$(nfq_binary)
    for k in "${hs[@]}"; do
      ns=$lan-h$k
      unshape "$k"
      if [ -n "$rate" ]; then
        # A link of that rate, as a switch port: packets of one MTU (no 64 KB GSO packets, each
        # 52 ms at 10 Mbit/s), a bucket of 2 ms at the rate (at least 16 KB) and a queue of 50 ms.
        # (A 256 KB bucket let 200 ms at 10 Mbit/s through at once and a 250 ms queue build.)
        # Behind the bucket, packets wait in Linux's default pfifo_fast, which sends by priority:
        # gossip's (SO_PRIORITY 6, band 0) ahead of bulk TCP (band 1). Each band holds
        # txqueuelen packets, set to what tbf's own 50 ms queue holds (at least 4).
        ip -n "$ns" link set dev lan0 gso_max_size 1514
        burst=$(awk -v r="$rate" 'BEGIN { b = r * 1e6 / 8 * 0.002; printf "%d", b < 16384 ? 16384 : b }')
        packets=$(awk -v r="$rate" -v b="$burst" 'BEGIN { p = int((r * 1e6 / 8 * 0.050 + b) / 1514); printf "%d", p < 4 ? 4 : p }')
        ip -n "$ns" link set dev lan0 txqueuelen "$packets"
        tc -n "$ns" qdisc add dev lan0 root handle 1: tbf rate "${rate}mbit" burst "$burst" latency 50ms
        tc -n "$ns" qdisc add dev lan0 parent 1:1 handle 10: pfifo_fast
      fi
      if [ -n "$loss" ]; then
        ip netns exec "$ns" iptables -A INPUT -i lan0 -m statistic --mode random \
          --probability "$(awk -v l="$loss" 'BEGIN { printf "%.6f", l / 100 }')" -j DROP
      fi
      if [ -n "$delay" ]; then
        us=$(awk -v d="$delay" 'BEGIN { printf "%d", d * 1000 + 0.5 }')
        ip netns exec "$ns" setsid "$nfq" 0 "$us" </dev/null >>"$state/h$k/nfq.log" 2>&1 &
        echo $! >"$state/h$k/nfq.pid"
        sleep 0.1
        kill -0 "$(cat "$state/h$k/nfq.pid")" 2>/dev/null || { cat "$state/h$k/nfq.log" >&2; die "nfq_delay did not start on h$k"; }
        # --queue-bypass: while no program listens on the queue, packets pass unheld.
        ip netns exec "$ns" iptables -t mangle -A PREROUTING -i lan0 -j NFQUEUE --queue-num 0 --queue-bypass
      fi
    done
    echo "$me: shaped $(printf 'h%s ' "${hs[@]}")with delay ${delay:-0} ms, loss ${loss:-0} %, rate ${rate:-unlimited} Mbit/s"
    ;;
  link)
    [ $# -eq 2 ] && { [ "$2" = down ] || [ "$2" = up ]; } || die "link NAME HOST down|up"
    k=$(host_number "$1")
    ip -n "$lan-h$k" link set lan0 "$2"
    ;;
  partition)
    [ $# -eq 2 ] && { [ "$2" = on ] || [ "$2" = off ]; } || die "partition NAME HOST on|off"
    k=$(host_number "$1")
    # Bridge port states: 0 disabled (forwards nothing, no carrier change), 3 forwarding.
    # (`ip link set ... type bridge_slave state 0` returns 0 here and changes nothing: read back.)
    want=$([ "$2" = on ] && echo disabled || echo forwarding)
    bridge -n "$brns" link set dev "p-h$k" state "$([ "$2" = on ] && echo 0 || echo 3)"
    bridge -n "$brns" link show dev "p-h$k" | grep -q "state $want" || die "bridge port p-h$k did not become $want"
    ;;
  exec)
    [ $# -ge 2 ] || die "exec NAME HOST CMD..."
    k=$(host_number "$1")
    shift
    exec ip netns exec "$lan-h$k" "$@"
    ;;
  addr)
    [ $# -eq 1 ] || die "addr NAME HOST"
    addr_of "$(host_number "$1")"
    ;;
  check)
    [ $# -eq 0 ] || [ $# -eq 2 ] || [ $# -eq 3 ] || die "check NAME [FROM TO [MB]]"
    from=$(host_number "${1:-h1}")
    to=$(host_number "${2:-h2}")
    probe=$root/deploy/tools/lan_probe.py
    ip netns exec "$lan-h$to" python3 "$probe" serve "$(addr_of "$to")" 4799 &
    server=$!
    trap 'kill "$server" 2>/dev/null || true' EXIT
    ip netns exec "$lan-h$from" python3 "$probe" rtt "$(addr_of "$to")" 4799 20
    ip netns exec "$lan-h$from" python3 "$probe" rate "$(addr_of "$to")" 4799 "${3:-20}"
    ;;
  down)
    [ $# -eq 0 ] || die "down NAME"
    lan_down
    echo "$me: LAN $lan down"
    ;;
  *) usage ;;
esac
