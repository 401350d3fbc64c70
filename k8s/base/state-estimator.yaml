# Estimates the loop delay from cmd_old and predicts UAV and obstacle states tau_hat ahead.
apiVersion: v1
kind: Service
metadata:
  name: state-estimator
  labels:
    app.kubernetes.io/name: state-estimator
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: state-estimator
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: state-estimator
  labels:
    app.kubernetes.io/name: state-estimator
    app.kubernetes.io/component: state_estimator
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: state-estimator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: state-estimator
        app.kubernetes.io/component: state_estimator
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/model.yaml", "--params", "/etc/paced5g/config/nmpc.yaml", "--params", "/etc/paced5g/config/estimator.yaml", "--params", "/etc/paced5g/config/realtime.yaml", "paced5g_control", "state_estimator"]
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/state_estimator"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/state_estimator", "--publishes", "/uav/predicted_state", "--publishes", "/obstacles/predicted_state", "--publishes", "/delay"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/state_estimator"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # Guaranteed QoS, one whole CPU: with the kubelet's static CPU manager an exclusive core
          # (flight: ~9 % of a core, RSS peak ~50 MiB; k8s/README.md, "Resources")
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 256Mi
