#!/bin/sh
# Makes the certificates of a tether (docs/topside.md, Authorization) into DIR (default: .):
#   ca.pem / ca-key.pem              the tether's own certificate authority (keep ca-key.pem offline);
#   vehicle.pem / vehicle-key.pem    the bridge's TLS listener (CN=rtd-vehicle, SAN: the IPs/names given);
#   operator.pem / operator-key.pem  a commanding topside (CN=rtd-operator: the ACL's subject).
# Usage: make-certs.sh DIR VEHICLE_IP_OR_NAME...   (e.g. make-certs.sh /etc/rtd/zenoh 10.0.0.2 vehicle.local)
# Needs openssl. Certificates are valid 825 days; keys are EC P-256. Used as is by the bridge's ACL test.
set -eu
dir=${1:-.}
shift || true
[ $# -gt 0 ] || set -- 127.0.0.1
san=""
for h in "$@"; do
    case $h in
        *[!0-9.]*) entry="DNS:$h" ;;
        *) entry="IP:$h" ;;
    esac
    san="${san:+$san,}$entry"
done
mkdir -p "$dir"
cd "$dir"
umask 077
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
key ca-key.pem
openssl req -x509 -new -key ca-key.pem -days 825 -subj "/CN=rtd-tether-ca" -out ca.pem \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
sign() { # name CN extensions
    key "$1-key.pem"
    openssl req -new -key "$1-key.pem" -subj "/CN=$2" -out "$1.csr" 2>/dev/null
    printf '%s\n' "$3" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca-key.pem -CAcreateserial -days 825 \
        -extfile "$1.ext" -out "$1.pem" 2>/dev/null
    rm -f "$1.csr" "$1.ext"
}
sign vehicle rtd-vehicle "subjectAltName=$san
extendedKeyUsage=serverAuth"
sign operator rtd-operator "subjectAltName=DNS:rtd-operator
extendedKeyUsage=clientAuth"
rm -f ca.srl
chmod 0644 ca.pem vehicle.pem operator.pem
echo "certificates in $(pwd): ca.pem, vehicle.pem (SAN $san), operator.pem (CN=rtd-operator)"
