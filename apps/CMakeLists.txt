# stereo CLI (apps/)
