# fabloc with Docker Compose: one fabloc-server per building complex, each with its own model
# volume, ports and API keys. Run from this directory:
#
#   cp api-keys.example.json api-keys.json     # then put your own key hashes in it (docs/deploy.md)
#   docker compose up -d --build               # podman: build the image, then podman-compose up -d
#   curl -s 127.0.0.1:8080/readyz              # (docs/deploy.md)
#
# `campus-a` serves the bundled UJIIndoorLoc data as its default site (trained on first start,
# about a minute; /readyz answers 200 afterwards). `campus-b` starts empty: train it with
#   fabloc train --http 127.0.0.1:8081 --token $ADMIN_TOKEN --site campus-b scans.csv.gz
# To run several replicas of one complex, give them one shared volume and put
# deploy/nginx/fabloc.conf in front (see deploy/kubernetes for the same with a Deployment).

x-fabloc: &fabloc
  build:
    context: ..
    dockerfile: Dockerfile
  image: fabloc:latest
  restart: unless-stopped
  secrets: [fabloc-api-keys]
  # SIGTERM drains requests in flight (--drain-seconds, 30 by default) before the process exits.
  stop_grace_period: 45s
  # As the Kubernetes Deployment runs it: nothing but the model volume is writable, no capability,
  # no privilege escalation.
  read_only: true
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  environment: &fabloc-env
    FABLOC_API_KEYS: /run/secrets/fabloc-api-keys
    FABLOC_LOG_LEVEL: info

services:
  campus-a:
    <<: *fabloc
    environment:
      <<: *fabloc-env
      FABLOC_DEFAULT_SITE: ujiindoorloc
    ports:
      - "8080:8080"
      - "50051:50051"
    volumes:
      - campus-a-models:/var/lib/fabloc/models

  campus-b:
    <<: *fabloc
    # No default site: its sites are trained through the API.
    command: ["--default-site", ""]
    ports:
      - "8081:8080"
      - "50052:50051"
    volumes:
      - campus-b-models:/var/lib/fabloc/models

volumes:
  campus-a-models:
  campus-b-models:

secrets:
  fabloc-api-keys:
    file: ./api-keys.json
