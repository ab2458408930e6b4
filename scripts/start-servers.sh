#!/usr/bin/env bash
# Start the servers the scale-out tests use, each only if nothing listens on its port yet:
# PostgreSQL (127.0.0.1:5432, user postgres, trust auth), Redis (127.0.0.1:6379) and
# RabbitMQ (127.0.0.1:5672, guest/guest). Installs the Debian packages of any that is
# missing. The tests fail (never skip) if a server is still not there afterwards.
set -euo pipefail

listening() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
missing=()
command -v pg_ctlcluster >/dev/null 2>&1 || missing+=(postgresql)
command -v redis-server >/dev/null 2>&1 || missing+=(redis-server)
command -v rabbitmq-server >/dev/null 2>&1 || missing+=(rabbitmq-server)
if [ "${#missing[@]}" -gt 0 ] && ! { listening 5432 && listening 6379 && listening 5672; }; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! listening 5432; then
    for version in $(ls /etc/postgresql); do
        $SUDO pg_ctlcluster --skip-systemctl-redirect "$version" main start || true
    done
fi
if ! listening 6379; then
    $SUDO mkdir -p /var/lib/redis /var/log/redis
    $SUDO redis-server --daemonize yes --bind 127.0.0.1 -::1 --port 6379 --save "" \
        --appendonly no --dir /var/lib/redis --logfile /var/log/redis/ci.log
fi
if ! listening 5672; then
    $SUDO rabbitmq-server -detached
fi

# RabbitMQ takes a few seconds to open its port.
for port in 5432 6379 5672; do
    for _ in $(seq 1 120); do
        listening "$port" && break
        sleep 0.5
    done
    listening "$port" || echo "start-servers: nothing listens on 127.0.0.1:$port" >&2
done
