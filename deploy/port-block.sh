# Sourced: port_block VAR takes a block of 20 ports for this shell and its children and sets VAR
# to its first port. The one port allocator of the tests (tests/port_block.hpp has the protocol):
# blocks 20000 + 20 k, k in [0, 600), below the ephemeral range (32768-60999); a block is this
# shell's while it holds an exclusive flock on $TMPDIR/ecove-port-blocks/<first port>.lock on
# fd 9, taken only when none of its ports is bound (TCP or UDP). The lock ends with the shell.
port_block() {
  local dir="${TMPDIR:-/tmp}/ecove-port-blocks" _pb_start _pb_i _pb_b _pb_p _pb_busy addr
  mkdir -p "$dir"
  _pb_start=$((RANDOM % 600)) # where the search starts; decides nothing
  for ((_pb_i = 0; _pb_i < 600; _pb_i++)); do
    _pb_b=$((20000 + ((_pb_start + _pb_i) % 600) * 20))
    exec 9>>"$dir/$_pb_b.lock"
    if flock -n 9; then
      # Local ports in /proc/net's tables: hex, after the last colon of field 2.
      _pb_busy=
      while read -r _ addr _; do
        _pb_p=$((16#${addr##*:}))
        if ((_pb_p >= _pb_b && _pb_p < _pb_b + 20)); then _pb_busy=$_pb_p; break; fi
      done < <(tail -q -n +2 /proc/net/tcp /proc/net/udp /proc/net/tcp6 /proc/net/udp6 2>/dev/null)
      if [ -z "$_pb_busy" ]; then
        printf -v "$1" '%d' "$_pb_b"
        return 0
      fi
    fi
    exec 9>&-
  done
  echo "port-block.sh: no free block of 20 ports in 20000-31999 (locks in $dir)" >&2
  return 1
}
