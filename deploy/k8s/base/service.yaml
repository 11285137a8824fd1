# Headless: gRPC keeps one HTTP/2 connection per client, so balance per
# request on the client (`tactool daemon --server tactool-planner:50051`
# resolves the name to every pod and balances round-robin; others use
# dns:/// + round_robin) or through an L7 proxy; a plain ClusterIP would pin
# each client to one pod.
apiVersion: v1
kind: Service
metadata:
  name: tactool-planner
  labels: { app: tactool-planner }
spec:
  clusterIP: None
  selector: { app: tactool-planner }
  ports:
    - { name: grpc, port: 50051, targetPort: grpc }
    - { name: metrics, port: 9100, targetPort: metrics }
