# The edge graph's ROS master, alone in its pod so that a node failure cannot take it down.
# The other pods reach it by this headless Service's name (ROS_MASTER_URI=http://ros-master:11311).
apiVersion: v1
kind: Service
metadata:
  name: ros-master
  labels:
    app.kubernetes.io/name: ros-master
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: ros-master
  ports:
    - name: xmlrpc
      port: 11311
      targetPort: xmlrpc
      protocol: TCP
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ros-master
  labels:
    app.kubernetes.io/name: ros-master
    app.kubernetes.io/component: master
    paced5g.io/ros: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: ros-master
  template:
    metadata:
      labels:
        app.kubernetes.io/name: ros-master
        app.kubernetes.io/component: master
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["roscore", "-p", "11311"]
          ports:
            - name: xmlrpc
              containerPort: 11311
              protocol: TCP
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "master"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "master"]
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
              memory: 128Mi
            limits:
              cpu: 500m
              memory: 256Mi
