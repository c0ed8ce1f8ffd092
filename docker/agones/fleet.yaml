# crumple as an Agones Fleet: each GameServer is one crumple-server process
# (one arena). The server reports Ready once it listens, Health every 2 s,
# each player (token subject) through the SDK's player tracking, and
# Shutdown when its match ends (--max-ticks) or on SIGTERM (drain).
#   kubectl create secret generic crumple-tokens --from-file=tokens=./tokens
#   kubectl apply -f docker/agones/fleet.yaml -f docker/agones/fleetautoscaler.yaml
# Player tracking is an Alpha feature of Agones: enable the PlayerTracking
# feature gate, or drop `players:` below (the server then only logs that
# the player calls failed).
apiVersion: agones.dev/v1
kind: Fleet
metadata:
  name: crumple
spec:
  replicas: 2
  scheduling: Packed
  template:
    spec:
      ports:
        - name: default
          portPolicy: Dynamic
          containerPort: 4433
          protocol: UDP
      health:
        # The server calls Health every --agones-health-ms (2000 ms).
        initialDelaySeconds: 10
        periodSeconds: 5
        failureThreshold: 3
      players:
        initialCapacity: 16
      template:
        spec:
          securityContext:
            runAsUser: 10001
            runAsGroup: 10001
            fsGroup: 10001
          containers:
            - name: crumple
              image: crumple:latest
              args:
                - --agones
                - --cars
                - "16"
                - --max-clients
                - "16"
                # One match of 15 minutes at 60 Hz, then Shutdown.
                - --max-ticks
                - "54000"
                - --log-format
                - json
                - --metrics-bind
                - 0.0.0.0:9100
              env:
                - name: CRUMPLE_BIND
                  value: 0.0.0.0:4433
                - name: CRUMPLE_TOKEN_SECRET_FILE
                  value: /secrets/tokens
                - name: CRUMPLE_CERT_OUT
                  value: /data/tls
              ports:
                - name: metrics
                  containerPort: 9100
                  protocol: TCP
              resources:
                # From the capacity model (docs/capacity.md): one arena of 16
                # cars and 16 clients at 60 Hz uses well under one core.
                requests:
                  cpu: 500m
                  memory: 128Mi
                limits:
                  cpu: "1"
                  memory: 512Mi
              volumeMounts:
                - name: tokens
                  mountPath: /secrets
                  readOnly: true
                - name: data
                  mountPath: /data
          volumes:
            - name: tokens
              secret:
                secretName: crumple-tokens
                defaultMode: 0400
            - name: data
              emptyDir: {}
