# The HTTP/JSON facade of fabloc-server (server/http_facade.h). Bodies are the proto3 JSON mapping of
# the messages in proto/fabloc/v1/localizer.proto: lowerCamelCase field names on output; snake_case
# or lowerCamelCase accepted on input; 64-bit integers as strings; enums by name; zero values
# printed. tests/server/openapi_test.cc checks that every path here is served and that the server
# serves no path missing here.
openapi: 3.0.3
info:
  title: fabloc
  version: "1"
  description: |
    WiFi indoor localization with FAB-MAP. A site is one building complex with its own trained
    model. The same operations are served over gRPC (service fabloc.v1.Localizer); this document
    describes the HTTP/JSON side.

    Authentication: when the server runs with --api-keys, every request needs
    `Authorization: Bearer <token>`. Localize, list and get need a key with scope `localize` (or
    `admin`) for the site; train and delete need scope `admin`. /healthz, /readyz and /metrics are
    open.

    Errors: a real HTTP status and the body
    `{"error": {"code": "NOT_FOUND", "reason": "SITE_NOT_FOUND", "message": "..."}}`, where `code`
    is the gRPC-style status name, `reason` a stable, finer cause to branch on (the list is the
    Error schema's; gRPC carries the same reason as a google.rpc.ErrorInfo in the status details)
    and `message` names the field or input that was wrong. 503 answers (a full localize or
    training queue, a site still training its first model) carry `Retry-After`. Every response
    carries `X-Request-Id` (the caller's, when it sent a usable one).
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
tags:
  - name: localization
  - name: sites
  - name: operations
  - name: dashboard
paths:
  /v1/sites/{site}:localize:
    post:
      tags: [localization]
      operationId: localize
      summary: Locate one WiFi scan in a site.
      parameters:
        - $ref: "#/components/parameters/Site"
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/LocalizeRequest"
            example:
              readings:
                - {bssid: WAP007, rssiDbm: -67}
                - {bssid: WAP019, rssiDbm: -81}
              topK: 3
      responses:
        "200":
          description: The location, its confidence and the best places.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/LocalizeResponse"
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "403": {$ref: "#/components/responses/PermissionDenied"}
        "404": {$ref: "#/components/responses/NotFound"}
        "413": {$ref: "#/components/responses/BadRequest"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/sites/{site}:localizeBatch:
    post:
      tags: [localization]
      operationId: localizeBatch
      summary: Locate many scans in one call (at most 1000), answered in order.
      description: |
        For backends that replay logs. Without `track` the scans are independent and answered in
        parallel. With `track: true` they are one track in order: the first scan's `trackToken` (if
        any) continues an existing track, every later scan continues the one before (later scans
        must not carry a token), and every answer carries its `trackToken`; send the last one with
        the next scan of the walk. With `replay: true` as well, the batch is answered as a recorded
        log: each answer's position is revised by the scans after it (a fixed-interval smoother over
        the tracked answers, cut where the track restarted, changed floor or jumped), where a live
        track answers each scan from those before it alone; building, floor, confidence,
        `accuracyM`, `trackReset` and the tokens stay the live answers'. Scans without
        `timestampMs` keep their answers. `replay` without `track` is a 400 naming `replay`.

        Every scan is answered. A scan that fails on its own content (a reading out of range, a
        bad `timestampMs`, or no known access point) gets an empty answer in its slot (no `location`,
        every other field at its default) and an
        entry in `errors` (its index, the code and reason a single localize of it would get, and a
        message naming `scans[i]`); the call still answers 200, and a track goes on across the
        failed scan from the last answered one. Errors of the whole call fail it: the site, the
        key, more than 1000 scans, a scan naming another site, or a refused first `trackToken`
        (400 naming `scans[0]: track_token`).
      parameters:
        - $ref: "#/components/parameters/Site"
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/LocalizeBatchRequest"
            example:
              track: true
              scans:
                - {timestampMs: "1765000000000", readings: [{bssid: WAP007, rssiDbm: -67}]}
                - {timestampMs: "1765000005000", readings: [{bssid: WAP007, rssiDbm: -71}]}
      responses:
        "200":
          description: One answer per scan, in order, and the scans that failed alone.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/LocalizeBatchResponse"
              example:
                answers:
                  - {site: campus, modelVersion: "000001", location: {building: 1, floor: 2, x: -7536.1, y: 4864920.4}, trackToken: "AQZjYW1wdXMG..."}
                  - {site: "", modelVersion: "", trackToken: ""}
                errors:
                  - {index: 1, code: NOT_FOUND, reason: NO_KNOWN_ACCESS_POINT, message: "scans[1]: site 'campus' knows none of the 1 access points of this scan (version 000001 of its model); no location can be given"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "403": {$ref: "#/components/responses/PermissionDenied"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/sites/{site}:train:
    post:
      tags: [sites]
      operationId: train
      summary: Train (or retrain) a site; answers once the new model is stored and serving.
      description: |
        The body is JSON (a TrainBody, or the whole gRPC stream as one TrainRequest
        `{"header": {...}, "scans": [...]}`), or `text/csv` in the UJIIndoorLoc layout (columns
        WAPnnn with 100 meaning "not heard", then LONGITUDE, LATITUDE, FLOOR, BUILDINGID and
        optionally USERID, PHONEID, TIMESTAMP). TrainOptions fields may also be given as query
        parameters, by proto or JSON name; they override the body's. Requests in flight keep
        being answered by the old model until the new one is swapped in.

        A training waits its turn when every training slot is busy (--train-threads run at once,
        --train-queue more may wait); only when the queue is full is it refused (503, reason
        TRAIN_QUEUE_FULL). `X-Request-Timeout-Ms` bounds the wait: a training still waiting then is
        answered 504. gRPC's deadline and cancellation do the same for the Train stream, whose
        initial metadata `x-train-queue-position` says how many trainings were ahead of it and
        trailing metadata `x-train-queue-wait-ms` how long it waited.
      parameters:
        - $ref: "#/components/parameters/Site"
        - name: X-Request-Timeout-Ms
          in: header
          description: How long the training may wait for a training slot, in milliseconds.
          schema: {type: integer, minimum: 1}
        - {name: bin_width_dbm, in: query, schema: {type: number}}
        - {name: pzge, in: query, schema: {type: number}}
        - {name: pzgne, in: query, schema: {type: number}}
        - {name: tune, in: query, schema: {type: boolean}}
        - {name: seed, in: query, schema: {type: string, format: uint64}}
        - {name: bin_lower_dbm, in: query, schema: {type: number}}
        - {name: bin_count, in: query, schema: {type: integer}}
        - {name: places_per_cluster, in: query, schema: {type: integer}}
        - {name: full_grid, in: query, schema: {type: boolean}}
      requestBody:
        required: true
        content:
          application/json:
            schema:
              oneOf:
                - $ref: "#/components/schemas/TrainBody"
                - $ref: "#/components/schemas/TrainRequest"
          text/csv:
            schema:
              type: string
      responses:
        "200":
          description: The site as it now serves.
          headers:
            X-Train-Queue-Position:
              description: Trainings ahead of this one when it was admitted (0 = started at once).
              schema: {type: integer}
            X-Train-Queue-Wait-Ms:
              description: How long it waited for its training slot.
              schema: {type: integer}
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/TrainResponse"
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "403": {$ref: "#/components/responses/PermissionDenied"}
        "413": {$ref: "#/components/responses/BadRequest"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/sites:
    get:
      tags: [sites]
      operationId: listSites
      summary: Every site with its model facts and state.
      responses:
        "200":
          description: The sites, by name.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/ListSitesResponse"
        "401": {$ref: "#/components/responses/Unauthenticated"}
  /v1/sites/{site}:
    get:
      tags: [sites]
      operationId: getSite
      summary: One site.
      parameters:
        - $ref: "#/components/parameters/Site"
      responses:
        "200":
          description: The site.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Site"
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "404": {$ref: "#/components/responses/NotFound"}
    delete:
      tags: [sites]
      operationId: deleteSite
      summary: Unload a site and remove its stored models.
      parameters:
        - $ref: "#/components/parameters/Site"
      responses:
        "200":
          description: Deleted.
          content:
            application/json:
              schema:
                type: object
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "403": {$ref: "#/components/responses/PermissionDenied"}
        "404": {$ref: "#/components/responses/NotFound"}
  /v1/sites/{site}/places:
    get:
      tags: [sites]
      operationId: listPlaces
      summary: The known places of the site's serving model, a page at a time (AIP-158).
      description: |
        Places come by placeId (the id `matches[].placeId` of a localize answer names). Pass the
        `nextPageToken` of one page as `pageToken` to get the next; the last page has an empty
        `nextPageToken`. A token belongs to one model version: after a retrain it is refused (400)
        and the listing starts again from the first page. Same authorization as getSite.
      parameters:
        - $ref: "#/components/parameters/Site"
        - {name: pageSize, in: query, description: "places per page; 0 or absent = 1000; above 10000 = 10000; negative = 400", schema: {type: integer}}
        - {name: pageToken, in: query, description: "a nextPageToken of the previous page", schema: {type: string}}
      responses:
        "200":
          description: One page of places.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/ListPlacesResponse"
              example:
                places:
                  - {placeId: 0, location: {building: 1, floor: 2, x: -7632.1, y: 4864982.2}}
                nextPageToken: cDE6MDAwMDAwMDAwMDAwMDAwMDAwMDE6MTAwMA
                modelVersion: "00000000000000000001"
                totalSize: 8921
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthenticated"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /:
    get:
      tags: [dashboard]
      operationId: dashboard
      summary: The dashboard, an HTML page served from the binary. It asks for an API key when the server has them and keeps it in the tab's session storage.
      security: [{}]
      responses:
        "200":
          description: The page (Content-Security-Policy allows this server only).
          content:
            text/html:
              schema: {type: string}
  /dashboard/app.js:
    get:
      tags: [dashboard]
      operationId: dashboardScript
      summary: The dashboard's script.
      security: [{}]
      responses:
        "200":
          description: The script.
          content:
            text/javascript:
              schema: {type: string}
  /dashboard/replay.js:
    get:
      tags: [dashboard]
      operationId: dashboardReplayScript
      summary: The dashboard's track replay (CSV of scans, localized through localizeBatch, animated on the plot).
      security: [{}]
      responses:
        "200":
          description: The script.
          content:
            text/javascript:
              schema: {type: string}
  /dashboard/style.css:
    get:
      tags: [dashboard]
      operationId: dashboardStyle
      summary: The dashboard's style sheet.
      security: [{}]
      responses:
        "200":
          description: The style sheet.
          content:
            text/css:
              schema: {type: string}
  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      summary: Liveness; 200 while the process runs.
      security: [{}]
      responses:
        "200":
          description: Alive.
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: {type: string, enum: [ok]}
  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      summary: Readiness; 503 while a stored site failed to load or the default site is still in its first training, else 200 (a new site training through the API does not count).
      security: [{}]
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Readiness"
        "503":
          description: Some site is still training its first model, or failed to load.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Readiness"
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus text exposition (requests by method, site and code; latency histograms;
        queue depth; loaded sites and their memory).
      security: [{}]
      responses:
        "200":
          description: Metrics.
          content:
            text/plain:
              schema:
                type: string
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: An API key from the server's --api-keys file.
  parameters:
    Site:
      name: site
      in: path
      required: true
      description: The site (building complex) name. It may not contain '/' or ':'.
      schema:
        type: string
  responses:
    BadRequest:
      description: A malformed request; the message names the field.
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    Unauthenticated:
      description: No bearer token, or an unknown one.
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    PermissionDenied:
      description: The key lacks the scope or the site.
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    NotFound:
      description: >
        The site does not exist (reason SITE_NOT_FOUND), or, for localize, none of the scan's
        access points is in the site's vocabulary, so there is no evidence to locate it by
        (reason NO_KNOWN_ACCESS_POINT).
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    Unavailable:
      description: >
        The localize queue is full (reason QUEUE_FULL), every training slot and queue place is
        taken (TRAIN_QUEUE_FULL), or the site has no model yet (SITE_NOT_SERVING); retry after
        Retry-After.
      headers:
        Retry-After:
          schema: {type: integer}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
  schemas:
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, reason, message]
          properties:
            code:
              type: string
              example: NOT_FOUND
            reason:
              type: string
              description: >
                A finer cause than the code (server/error_reason.h); errors without one repeat the
                code's name. SITE_NOT_FOUND: no such site. NO_KNOWN_ACCESS_POINT: no reading of
                the scan is of an access point the site knows. ROUTE_NOT_FOUND: no such HTTP route.
                SITE_NOT_SERVING: the site has no model (its first training runs, or it failed).
                SITE_TRAINING: the site is training (a second training, or a delete, must wait).
                SITE_DELETING: the site is being deleted. QUEUE_FULL: the localize queue is full.
                TRAIN_QUEUE_FULL: every training slot and queue place is taken. STORAGE_FAILED:
                the model directory refused a write or delete (the previous model keeps serving).
              enum: [SITE_NOT_FOUND, NO_KNOWN_ACCESS_POINT, ROUTE_NOT_FOUND, SITE_NOT_SERVING,
                     SITE_TRAINING, SITE_DELETING, QUEUE_FULL, TRAIN_QUEUE_FULL, STORAGE_FAILED,
                     CANCELLED, INVALID_ARGUMENT, DEADLINE_EXCEEDED, NOT_FOUND, ALREADY_EXISTS,
                     PERMISSION_DENIED, RESOURCE_EXHAUSTED, FAILED_PRECONDITION, ABORTED,
                     UNIMPLEMENTED, INTERNAL, UNAVAILABLE, DATA_LOSS, UNAUTHENTICATED]
              example: SITE_NOT_FOUND
            message:
              type: string
              example: site 'campus-b' does not exist
    Reading:
      type: object
      required: [bssid, rssiDbm]
      properties:
        bssid: {type: string, example: "00:11:22:33:44:55"}
        rssiDbm:
          type: number
          example: -67
          description: Required; a reading without it is refused (400 naming readings[i].rssi_dbm).
    Location:
      type: object
      properties:
        building: {type: integer}
        floor: {type: integer}
        x: {type: number, description: metres}
        y: {type: number, description: metres}
    AnswerMode:
      type: string
      enum: [ANSWER_MODE_UNSPECIFIED, ANSWER_MODE_POSTERIOR, ANSWER_MODE_TOP1]
    LocalizeRequest:
      type: object
      properties:
        site: {type: string, description: "empty, or the site in the path"}
        readings:
          type: array
          items: {$ref: "#/components/schemas/Reading"}
        topK: {type: integer, description: "place matches to return (0: none)"}
        answer: {$ref: "#/components/schemas/AnswerMode"}
        trackToken:
          type: string
          maxLength: 1024
          description: |
            Tracking: the `trackToken` of this phone's previous answer; the scan continues that
            track. Opaque (base64url, typically about 150 characters, never more than 1024), bound
            to the site and model version. A malformed or altered token, or another site's, is a
            400 naming `track_token`.
        timestampMs:
          type: string
          format: int64
          description: |
            When the scan was taken, the phone's clock in Unix milliseconds. Sending it, or a
            token, asks for a tracked answer; with no token it starts a track.
    TrackReset:
      type: object
      description: Why the request's token did not continue its track; the answer is the scan's own.
      properties:
        reason:
          type: string
          enum: [REASON_UNSPECIFIED, MODEL_CHANGED, EXPIRED, TIME_WENT_BACKWARDS, GAP, UNEXPLAINED_MOTION]
          description: |
            MODEL_CHANGED: the site was retrained since the token was issued. EXPIRED: issued more
            than 10 minutes ago. TIME_WENT_BACKWARDS: timestampMs before the track's last scan.
            GAP: more than 120 s since its last scan. UNEXPLAINED_MOTION: the scan is beyond where
            the track could have walked.
        message: {type: string}
    LocalizeBatchRequest:
      type: object
      properties:
        site: {type: string, description: "empty, or the site in the path"}
        scans:
          type: array
          maxItems: 1000
          items: {$ref: "#/components/schemas/LocalizeRequest"}
        track: {type: boolean, description: "the scans are one track, in order"}
        replay: {type: boolean, description: "with track: answer the batch as a recorded log, each position revised by the later scans"}
    LocalizeBatchResponse:
      type: object
      properties:
        answers:
          type: array
          description: One per scan, in order; empty (no `location`) for a scan listed in `errors`.
          items: {$ref: "#/components/schemas/LocalizeResponse"}
        errors:
          type: array
          description: The scans that failed on their own, by index (absent when none did).
          items: {$ref: "#/components/schemas/ScanError"}
    ScanError:
      type: object
      properties:
        index: {type: integer, description: "the scan's position in `scans`"}
        code: {type: string, description: "the code a single localize of the scan would fail with, e.g. NOT_FOUND"}
        reason: {type: string, description: "as in error bodies, e.g. NO_KNOWN_ACCESS_POINT"}
        message: {type: string, description: "names the scan: scans[3]: ..."}
    PlaceMatch:
      type: object
      properties:
        placeId: {type: integer}
        probability: {type: number}
        location: {$ref: "#/components/schemas/Location"}
        logLikelihood: {type: number}
    LocalizeResponse:
      type: object
      properties:
        site: {type: string}
        modelVersion: {type: string}
        location: {$ref: "#/components/schemas/Location"}
        confidence: {type: number}
        newPlaceProbability:
          type: number
          description: Probability that the scan was taken where the site was not surveyed (an unmapped floor or area), fitted per site at training on held-out scans of a floor left out of a trial model.
        matches:
          type: array
          items: {$ref: "#/components/schemas/PlaceMatch"}
        unknownBssids: {type: integer}
        knownReadings: {type: integer}
        accuracyM:
          type: number
          description: Radius (m) around location holding the true position 68 % of the time, calibrated per site on held-out training scans; 0 or absent = unknown.
        trackToken:
          type: string
          description: "tracking only: send it with the phone's next scan (empty otherwise)"
        trackReset: {$ref: "#/components/schemas/TrackReset"}
    LabelledScan:
      type: object
      properties:
        readings:
          type: array
          items: {$ref: "#/components/schemas/Reading"}
        location: {$ref: "#/components/schemas/Location"}
        userId: {type: integer, description: "-1: unknown"}
        phoneId: {type: integer, description: "-1: unknown"}
        timestamp: {type: string, format: int64}
    TrainOptions:
      type: object
      properties:
        binWidthDbm: {type: number, description: "0: 5 dBm"}
        pzge: {type: number, description: "with pzgne: fixed detector (0: tune)"}
        pzgne: {type: number}
        tune: {type: boolean}
        seed: {type: string, format: uint64, description: "0: 1"}
        binLowerDbm: {type: number, description: "0: -110 dBm"}
        binCount: {type: integer}
        placesPerCluster: {type: integer, description: "0: 10"}
        fullGrid: {type: boolean}
    TrainBody:
      type: object
      properties:
        site: {type: string, description: "empty, or the site in the path"}
        options: {$ref: "#/components/schemas/TrainOptions"}
        scans:
          type: array
          items: {$ref: "#/components/schemas/LabelledScan"}
    TrainRequest:
      type: object
      properties:
        header:
          type: object
          properties:
            site: {type: string}
            options: {$ref: "#/components/schemas/TrainOptions"}
        scans:
          type: array
          items: {$ref: "#/components/schemas/LabelledScan"}
    Site:
      type: object
      properties:
        name: {type: string}
        modelVersion: {type: string}
        places: {type: integer}
        accessPoints: {type: integer}
        features: {type: integer}
        trainedAt: {type: string, format: date-time}
        state:
          type: string
          enum: [STATE_UNSPECIFIED, SERVING, TRAINING, FAILED]
        retraining: {type: boolean}
        error: {type: string}
        pzge: {type: number}
        pzgne: {type: number}
        binWidthDbm: {type: number}
        memoryBytes: {type: string, format: uint64}
    TrainResponse:
      type: object
      properties:
        site: {$ref: "#/components/schemas/Site"}
        scans: {type: integer}
        trainSeconds: {type: number}
    ListSitesResponse:
      type: object
      properties:
        sites:
          type: array
          items: {$ref: "#/components/schemas/Site"}
    Place:
      type: object
      properties:
        placeId: {type: integer}
        location: {$ref: "#/components/schemas/Location"}
    ListPlacesResponse:
      type: object
      properties:
        places:
          type: array
          items: {$ref: "#/components/schemas/Place"}
        nextPageToken: {type: string, description: "empty on the last page"}
        modelVersion: {type: string}
        totalSize: {type: integer}
    Readiness:
      type: object
      properties:
        ready: {type: boolean}
        sites:
          type: array
          items:
            type: object
            properties:
              name: {type: string}
              state: {type: string}
              modelVersion: {type: string}
              retraining: {type: boolean}
              error: {type: string}
