name: broken
model: {type: unicycle
feedback: none
