# One pod, for a laptop cluster (kind, minikube): kubectl apply -k deploy/k8s/overlays/dev
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patches:
  - target: { kind: Deployment, name: tactool-planner }
    patch: |-
      - op: add
        path: /spec/replicas
        value: 1
