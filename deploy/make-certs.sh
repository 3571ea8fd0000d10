#!/usr/bin/env bash
# Make a test certificate authority and the certificates of the TLS deployment (mutual TLS).
#
#   deploy/make-certs.sh DIR [ROBOT_HOST [ROBOT_IP]]
#
# DIR gets (PEM; keys are PKCS#8, EC P-256, mode 600):
#   ca.pem / ca.key                   the accessibot test CA (root_ca_certificate of every side)
#   router.pem / router.key           the robot's router: CN robot.router, SAN DNS:localhost,
#                                     IP:127.0.0.1, DNS:ROBOT_HOST (default accessibot-robot.local)
#                                     and IP:ROBOT_IP if given; the laptop connects to that name
#   wizard.pem / wizard.key           the operator's wizard client: CN wizard.operator
#   console.pem / console.key         the operator's web console served over HTTPS (when it
#                                     listens beyond loopback): CN wizard.console, serverAuth,
#                                     SAN DNS:localhost, IP:127.0.0.1, DNS:$LAPTOP_HOST (default
#                                     accessibot-laptop.local) and IP:$LAPTOP_IP if set; the
#                                     browser that opens it must trust ca.pem
#   sensor.pem, perception.pem,       one per robot service, if it connects over TLS instead of
#   nisa.pem, behaviour.pem (+ .key)  loopback: CN robot.<service> (its own keys only, see
#                                     robot-router-tls.json5)
#   intruder-ca.pem, intruder.pem/key a client "wizard.operator" signed by ANOTHER CA (tests: it
#                                     must be refused at the handshake)
#
# Idempotent: an existing CA is kept; a certificate is made again only when it is missing or no
# longer verifies against its CA. Delete DIR to start over. These are test certificates (10 years,
# no revocation): for a real deployment keep ca.key offline.
set -euo pipefail

usage() { echo "usage: $0 DIR [ROBOT_HOST [ROBOT_IP]]" >&2; exit 2; }
[[ $# -ge 1 && $# -le 3 ]] || usage
DIR=$1
ROBOT_HOST=${2:-accessibot-robot.local}
ROBOT_IP=${3:-}
LAPTOP_HOST=${LAPTOP_HOST:-accessibot-laptop.local}
LAPTOP_IP=${LAPTOP_IP:-}
DAYS=3650
command -v openssl >/dev/null || { echo "$0: error: openssl not found" >&2; exit 2; }
[[ $ROBOT_HOST =~ ^[A-Za-z0-9.-]+$ ]] || { echo "$0: error: bad ROBOT_HOST '$ROBOT_HOST'" >&2; exit 2; }
if [[ -n $ROBOT_IP && ! $ROBOT_IP =~ ^[0-9.]+$|: ]]; then
  echo "$0: error: bad ROBOT_IP '$ROBOT_IP'" >&2; exit 2
fi
[[ $LAPTOP_HOST =~ ^[A-Za-z0-9.-]+$ ]] || { echo "$0: error: bad LAPTOP_HOST '$LAPTOP_HOST'" >&2; exit 2; }
if [[ -n $LAPTOP_IP && ! $LAPTOP_IP =~ ^[0-9.]+$|: ]]; then
  echo "$0: error: bad LAPTOP_IP '$LAPTOP_IP'" >&2; exit 2
fi
mkdir -p "$DIR"
umask 077

newkey() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

# make_ca NAME CN: a self-signed CA (keyCertSign only; rustls rejects v1 / non-CA roots)
make_ca() {
  local name=$1 cn=$2
  [[ -s $DIR/$name.pem && -s $DIR/$name.key ]] && return 0
  newkey "$DIR/$name.key"
  openssl req -x509 -new -key "$DIR/$name.key" -sha256 -days "$DAYS" -subj "/O=accessibot/CN=$cn" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -addext "subjectKeyIdentifier=hash" -out "$DIR/$name.pem" 2>/dev/null
  echo "made $DIR/$name.pem"
}

# san_ok CERT SAN: every name of SAN (DNS:x,IP:y) is in the certificate (a changed host remakes it)
san_ok() {
  local have item
  have=$(openssl x509 -in "$1" -noout -ext subjectAltName 2>/dev/null | tr -d ' ' | tr ',' '\n' |
         sed 's/^IPAddress:/IP:/')
  [[ -z $2 ]] && return 0
  for item in ${2//,/ }; do
    grep -qxF "$item" <<<"$have" || return 1
  done
}

# make_leaf NAME CA CN EKU [SAN]: an end-entity certificate signed by CA
make_leaf() {
  local name=$1 ca=$2 cn=$3 eku=$4 san=${5:-}
  if [[ -s $DIR/$name.pem && -s $DIR/$name.key ]] &&
     openssl verify -CAfile "$DIR/$ca.pem" "$DIR/$name.pem" >/dev/null 2>&1 &&
     san_ok "$DIR/$name.pem" "$san"; then
    return 0
  fi
  local ext=$DIR/$name.ext
  {
    echo "basicConstraints=critical,CA:FALSE"
    echo "keyUsage=critical,digitalSignature"
    echo "extendedKeyUsage=$eku"
    echo "authorityKeyIdentifier=keyid"
    [[ -n $san ]] && echo "subjectAltName=$san"
  } >"$ext"
  newkey "$DIR/$name.key"
  openssl req -new -key "$DIR/$name.key" -subj "/O=accessibot/CN=$cn" -out "$DIR/$name.csr" 2>/dev/null
  openssl x509 -req -in "$DIR/$name.csr" -CA "$DIR/$ca.pem" -CAkey "$DIR/$ca.key" \
    -CAcreateserial -days "$DAYS" -sha256 -extfile "$ext" -out "$DIR/$name.pem" 2>/dev/null
  rm -f "$DIR/$name.csr" "$ext"
  echo "made $DIR/$name.pem ($cn)"
}

make_ca ca "accessibot test CA"
make_ca intruder-ca "some other CA"

SAN="DNS:localhost,IP:127.0.0.1,DNS:$ROBOT_HOST"
[[ -n $ROBOT_IP ]] && SAN="$SAN,IP:$ROBOT_IP"
# the router is also a client of other routers (router-to-router), hence both usages
make_leaf router ca robot.router serverAuth,clientAuth "$SAN"
make_leaf wizard ca wizard.operator clientAuth
CONSOLE_SAN="DNS:localhost,IP:127.0.0.1,DNS:$LAPTOP_HOST"
[[ -n $LAPTOP_IP ]] && CONSOLE_SAN="$CONSOLE_SAN,IP:$LAPTOP_IP"
make_leaf console ca wizard.console serverAuth "$CONSOLE_SAN"
for service in sensor perception nisa behaviour; do
  make_leaf "$service" ca "robot.$service" clientAuth
done
make_leaf intruder intruder-ca wizard.operator clientAuth
rm -f "$DIR"/*.srl
chmod 644 "$DIR"/*.pem
