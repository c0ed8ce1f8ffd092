# Keeps two Ready crumple GameServers in reserve for allocation, between 2
# and 20 in all.
apiVersion: autoscaling.agones.dev/v1
kind: FleetAutoscaler
metadata:
  name: crumple-autoscaler
spec:
  fleetName: crumple
  policy:
    type: Buffer
    buffer:
      bufferSize: 2
      minReplicas: 2
      maxReplicas: 20
