#!/usr/bin/env bash
# The Kubernetes manifests against the Kubernetes API's own schemas, for every release they
# are meant for (1.29-1.37; backoffLimitPerIndex is beta from 1.29), with
# `kubernetes-validate --strict` (PyPI; it bundles each release's schemas and rejects
# unknown fields). A manifest with a misspelt field must be refused, so the check cannot
# pass by checking nothing. The image (assets/cluster/Containerfile) is built by hand.
#
#   .ci/k8s.sh KUBERNETES_VALIDATE
set -euo pipefail
KV="${1:?usage: .ci/k8s.sh KUBERNETES_VALIDATE}"
cd "$(dirname "${BASH_SOURCE[0]}")/.."
manifests=(assets/cluster/k8s-*.yaml)
for minor in $(seq 29 37); do
  "$KV" --strict --quiet -k "1.$minor.0" "${manifests[@]}" ||
    { echo "k8s: the manifests fail Kubernetes 1.$minor's schema" >&2; exit 1; }
done
echo "k8s: ${manifests[*]} pass the strict schemas of Kubernetes 1.29-1.37"
bad="$(mktemp --suffix=.yaml)"
trap 'rm -f "$bad"' EXIT
sed 's/backoffLimitPerIndex:/backofLimitPerIndex:/' assets/cluster/k8s-indexed-job.yaml >"$bad"
if "$KV" --strict --quiet -k 1.37.0 "$bad" >/dev/null 2>&1; then
  echo "k8s: a misspelt field passed the strict schema: the check checks nothing" >&2
  exit 1
fi
echo "k8s: a misspelt field is refused, as it must be"
