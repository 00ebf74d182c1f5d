#!/usr/bin/env bash
# A throwaway PostgreSQL cluster for the tests: Debian's postgresql package
# (installed if missing), initdb into a temporary folder, started on a free
# loopback port with trust authentication. Prints the superuser URL on stdout.
#   url=$(scripts/pg-throwaway.sh start [DIR])   # DIR: a new folder the postgres user can reach (default: one in /tmp)
#   scripts/pg-throwaway.sh stop DIR
# As root, the server runs as the `postgres` user (initdb refuses root).
set -euo pipefail

# The newest server's binaries (the client package alone has a bin folder too, without initdb).
bindir() { ls /usr/lib/postgresql/*/bin/initdb 2>/dev/null | sort -V | tail -n 1 | xargs -r dirname; }
as_pg() { if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }

case "${1:-}" in
start)
  if [ -z "$(bindir)" ]; then
    echo "installing Debian's postgresql" >&2
    export DEBIAN_FRONTEND=noninteractive
    (apt-get update -qq && apt-get install -y -qq postgresql) > /tmp/swayfit-apt-postgresql.log 2>&1 \
      || { tail -20 /tmp/swayfit-apt-postgresql.log >&2; echo "could not install postgresql" >&2; exit 1; }
  fi
  bin=$(bindir)
  dir=${2:-}
  if [ -n "$dir" ]; then mkdir -p "$dir"; else dir=$(mktemp -d /tmp/swayfit-pg.XXXXXX); fi
  chmod 755 "$dir"
  if [ "$(id -u)" = 0 ]; then
    chown postgres "$dir"
    runuser -u postgres -- test -w "$dir" \
      || { echo "$dir: the postgres user cannot reach it (a parent folder is closed); use one under /tmp" >&2; exit 1; }
  fi
  port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  as_pg "$bin/initdb" -D "$dir/data" -U postgres --auth=trust -E UTF8 > "$dir/initdb.log" 2>&1 \
    || { cat "$dir/initdb.log" >&2; exit 1; }
  # fsync off: a throwaway cluster need not survive a power cut.
  as_pg "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
    -o "-p $port -k $dir -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200" start > /dev/null \
    || { cat "$dir/server.log" >&2; exit 1; }
  echo "PostgreSQL in $dir on port $port" >&2
  echo "postgres://postgres@127.0.0.1:$port/postgres"
  ;;
stop)
  dir=${2:?usage: pg-throwaway.sh stop DIR}
  as_pg "$(bindir)/pg_ctl" -D "$dir/data" -m immediate stop > /dev/null 2>&1 || true
  rm -rf "$dir"
  ;;
*)
  echo "usage: pg-throwaway.sh start [DIR] | stop DIR" >&2
  exit 2
  ;;
esac
