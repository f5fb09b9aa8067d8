# API keys of fabloc-server (server/auth.h): only SHA-256 hashes of the tokens, never the tokens.
# Make a token and its hash with:
#   token=$(openssl rand -hex 24); printf %s "$token" | sha256sum
# The server re-reads the file on SIGHUP; after editing the Secret, restart the pods
# (kubectl -n fabloc rollout restart deployment/fabloc) or send SIGHUP once the file has updated.
apiVersion: v1
kind: Secret
metadata:
  name: fabloc-api-keys
  labels:
    app.kubernetes.io/name: fabloc
type: Opaque
stringData:
  api-keys.json: |
    {"keys": [
      {"name": "mobile-app", "sha256": "REPLACE-with-sha256-of-the-app-token", "scope": "localize", "sites": ["*"]},
      {"name": "ops", "sha256": "REPLACE-with-sha256-of-the-admin-token", "scope": "admin", "sites": ["*"]}
    ]}
