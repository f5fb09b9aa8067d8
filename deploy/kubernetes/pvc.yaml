# The model directory every replica shares: a site retrained on one replica is stored here and the
# others load it within --watch-interval-ms. ReadWriteMany needs a storage class that offers it
# (NFS, CephFS, EFS, Azure Files, Filestore...); set storageClassName to yours.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: fabloc-models
  labels:
    app.kubernetes.io/name: fabloc
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 5Gi
  # storageClassName: nfs-client
