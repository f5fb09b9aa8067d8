# fabloc on Kubernetes: `kubectl apply -k deploy/kubernetes` (after putting real key hashes in
# secret.yaml and your registry's image name below). See docs/deploy.md.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: fabloc
resources:
  - namespace.yaml
  - secret.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: fabloc
    newName: registry.example.com/fabloc
    newTag: "0.1.0"
