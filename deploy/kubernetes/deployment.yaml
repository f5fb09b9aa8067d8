# fabloc-server replicas on one shared model directory. Liveness is /healthz (the process answers);
# readiness is /readyz (every stored site is loaded and serving), so a pod that is still loading or
# training its first model gets no traffic.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fabloc
  labels:
    app.kubernetes.io/name: fabloc
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: fabloc
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: fabloc
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM drains requests in flight (--drain-seconds, 30 by default) before the process exits.
      terminationGracePeriodSeconds: 45
      # The Pod Security Standard "restricted" (namespace.yaml enforces it): non-root, the runtime's
      # seccomp profile, no privilege escalation, no capabilities.
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # The server never calls the Kubernetes API.
      automountServiceAccountToken: false
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: fabloc
      containers:
        - name: fabloc-server
          image: fabloc
          imagePullPolicy: IfNotPresent
          env:
            - name: FABLOC_API_KEYS
              value: /etc/fabloc/api-keys.json
            # The container sees the node's cores; match the localize pool to the CPU limit.
            - name: FABLOC_THREADS
              value: "2"
            - name: FABLOC_WATCH_INTERVAL_MS
              value: "2000"
            - name: FABLOC_LOG_LEVEL
              value: info
          ports:
            - name: http
              containerPort: 8080
            - name: grpc
              containerPort: 50051
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          lifecycle:
            # Let the Service drop this pod from its endpoints before the drain starts.
            preStop:
              exec:
                command: ["sleep", "5"]
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: models
              mountPath: /var/lib/fabloc/models
            - name: api-keys
              mountPath: /etc/fabloc
              readOnly: true
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: fabloc-models
        - name: api-keys
          secret:
            secretName: fabloc-api-keys
