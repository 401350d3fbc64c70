# The edge end of the encrypted UDP tunnel: the only way in from the drone. The onboard tunnel
# dials the NodePort (through carrier NAT); replies leave on the same UDP flow.
apiVersion: v1
kind: Service
metadata:
  name: udp-tunnel
  labels:
    app.kubernetes.io/name: udp-tunnel
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: udp-tunnel
---
# What the drone dials: <any node's address>:<nodePort>/UDP (the overlays give each drone its own).
apiVersion: v1
kind: Service
metadata:
  name: udp-tunnel-public
  labels:
    app.kubernetes.io/name: udp-tunnel
spec:
  type: NodePort
  # Keep the client's address (the drone's NAT mapping) and skip a second SNAT hop.
  externalTrafficPolicy: Local
  selector:
    app.kubernetes.io/name: udp-tunnel
  ports:
    - name: tunnel
      protocol: UDP
      port: 47000
      targetPort: tunnel
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: udp-tunnel
  labels:
    app.kubernetes.io/name: udp-tunnel
    app.kubernetes.io/component: udp_tunnel
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: udp-tunnel
  template:
    metadata:
      labels:
        app.kubernetes.io/name: udp-tunnel
        app.kubernetes.io/component: udp_tunnel
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/edge.yaml", "--params", "/etc/paced5g/config/realtime.yaml", "paced5g_tunnel", "udp_tunnel", "_role:=edge", "_key_file:=/etc/paced5g/tunnel-key/tunnel.key"]
          ports:
            - name: tunnel
              containerPort: 47000
              protocol: UDP
          volumeMounts:
            - name: tunnel-key
              mountPath: /etc/paced5g/tunnel-key
              readOnly: true
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/udp_tunnel"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/udp_tunnel", "--publishes", "/uav/odometry", "--publishes", "/obstacle/odometry", "--publishes", "/cmd_old"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/udp_tunnel"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # Guaranteed QoS, one whole CPU: with the kubelet's static CPU manager an exclusive core
          # (flight: ~4-5 % of a core, RSS peak ~57 MiB; k8s/README.md, "Resources")
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 256Mi
      volumes:
        # Created outside kustomize, never committed: see k8s/README.md ("The tunnel key").
        - name: tunnel-key
          secret:
            secretName: paced5g-tunnel-key
            defaultMode: 0440
            items:
              - key: tunnel.key
                path: tunnel.key
