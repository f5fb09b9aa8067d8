# `fabloc`: one virtual IP for HTTP and gRPC. kube-proxy balances connections, not requests, and
# a gRPC client keeps one HTTP/2 connection, so gRPC callers should either go through an L7
# balancer (deploy/nginx/fabloc.conf, or an ingress with gRPC support) or resolve the headless
# `fabloc-pods` service and balance themselves (target dns:///fabloc-pods.fabloc:50051 with the
# round_robin policy).
apiVersion: v1
kind: Service
metadata:
  name: fabloc
  labels:
    app.kubernetes.io/name: fabloc
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: fabloc
  ports:
    - name: http
      port: 8080
      targetPort: http
      appProtocol: http
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
---
apiVersion: v1
kind: Service
metadata:
  name: fabloc-pods
  labels:
    app.kubernetes.io/name: fabloc
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: fabloc
  ports:
    - name: http
      port: 8080
      targetPort: http
    - name: grpc
      port: 50051
      targetPort: grpc
