# Serves optimizer/solve with the solver precompiled into the image. requests == limits: Guaranteed
# QoS, so a static CPU manager can pin it and the solve is not CFS-throttled.
apiVersion: v1
kind: Service
metadata:
  name: optimizer
  labels:
    app.kubernetes.io/name: optimizer
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: optimizer
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: optimizer
  labels:
    app.kubernetes.io/name: optimizer
    app.kubernetes.io/component: optimizer
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: optimizer
  template:
    metadata:
      labels:
        app.kubernetes.io/name: optimizer
        app.kubernetes.io/component: optimizer
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/model.yaml", "--params", "/etc/paced5g/config/optimizer.yaml", "paced5g_control", "optimizer"]
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer", "--serves", "/optimizer/solve"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 1Gi
